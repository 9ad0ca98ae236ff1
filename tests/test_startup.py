"""Start-up imports only what a command needs: ``--help`` and ``--version`` import neither
torch nor roma (nor numpy), and ``info`` on a BVH reads it without torch.

Times are measured by ``benchmarks/bench_startup.py``; here only what is imported."""

from __future__ import annotations

import json
import subprocess
import sys

from test_io_bvh import small_bvh_text

HEAVY = ("torch", "roma", "numpy", "moderngl", "imgui_bundle", "scipy")


def imported_by(argv: list[str]) -> dict:
    """Run ``motionscope ARGV`` in a fresh interpreter; return its exit code and which of
    ``HEAVY`` it imported."""
    code = (
        "import json, sys\n"
        "from motionscope.cli import main\n"
        "try:\n"
        f"    rc = main({argv!r})\n"
        "except SystemExit as e:\n"
        "    rc = e.code\n"
        f"print(json.dumps({{'rc': rc, 'heavy': [m for m in {HEAVY!r} if m in sys.modules]}}), file=sys.stderr)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    return json.loads(res.stderr.strip().splitlines()[-1])


def test_help_and_version_import_neither_torch_nor_roma():
    for argv in (["--help"], ["--version"], ["fit", "--help"], ["view", "--help"], ["render", "--help"]):
        out = imported_by(argv)
        assert out["rc"] == 0, argv
        assert out["heavy"] == [], f"motionscope {' '.join(argv)} imported {out['heavy']}"


def test_info_on_a_bvh_needs_no_torch(tmp_path):
    path = tmp_path / "small.bvh"
    path.write_text(small_bvh_text())
    out = imported_by(["info", str(path), "--json"])
    assert out["rc"] == 0
    assert "torch" not in out["heavy"] and "roma" not in out["heavy"]
