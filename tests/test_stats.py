"""Dataset statistics and filtering: the jerk and skating measures on analytic motions, the
filter dropping a jittered clip, and ``motionscope stats`` on procedural and CMU data."""

from __future__ import annotations

import json
import os
import re

import numpy as np
import pytest

from motionscope.cli import main
from motionscope.engine.motion import Motion
from motionscope.engine.stats import foot_skating_ratio, mean_jerk, pose_features


def _cubic(fps: float, seconds: float = 2.0, jerk: float = 6.0, joints: int = 5) -> np.ndarray:
    t = np.arange(int(seconds * fps)) / fps
    x = jerk * t**3 / 6.0  # third derivative = jerk, exactly
    out = np.zeros((len(t), joints, 3))
    out[..., 0] = x[:, None]
    return out


def test_mean_jerk_of_a_cubic_is_its_third_derivative_at_any_fps():
    for fps in (20.0, 30.0, 120.0):
        assert mean_jerk(_cubic(fps), fps) == pytest.approx(6.0, rel=1e-6)


def test_mean_jerk_of_a_sinusoid_matches_the_analytic_average():
    fps, amp, omega = 120.0, 0.1, 2 * np.pi * 1.5
    t = np.arange(int(8 * fps)) / fps
    joints = np.zeros((len(t), 2, 3))
    joints[:, :, 1] = (amp * np.sin(omega * t))[:, None]
    # |d3/dt3 A sin(wt)| = A w^3 |cos(wt)|, averaging to A w^3 * 2/pi over whole periods
    assert mean_jerk(joints, fps) == pytest.approx(amp * omega**3 * 2 / np.pi, rel=0.01)
    assert np.isnan(mean_jerk(joints[:3], fps))


def test_foot_skating_counts_sliding_low_feet_only():
    fps = 30.0
    t = np.arange(60) / fps
    joints = np.zeros((60, 4, 3))
    ids = (7, 8, 10, 11)
    joints[:, :, 1] = 0.02
    assert foot_skating_ratio(joints, fps, ids) == 0.0  # standing still
    joints[:, 0, 0] = 1.0 * t  # one foot slides at 1 m/s along the floor
    assert foot_skating_ratio(joints, fps, ids) == pytest.approx(0.25)
    walking = joints.copy()
    walking[:, 0, 1] = 0.3  # ... unless it is in the air
    walking[0, 0, 1] = 0.02
    assert foot_skating_ratio(walking, fps, ids) == 0.0
    assert np.isnan(foot_skating_ratio(joints[:, :, :], fps, (0, 1, 2, 3)))  # no foot joints


def test_pose_features_ignore_heading_and_body_size(default_body):
    from motionscope.assets_procedural.motions import generate_clip

    a = generate_clip("squat", 2, body=default_body, heading=0.0)
    b = generate_clip("squat", 2, body=default_body, heading=1.3)
    fa = pose_features(a.compute_joints(default_body), range(55))
    fb = pose_features(b.compute_joints(default_body), range(55))
    assert fa.shape == fb.shape and fa.shape[1] == 30
    np.testing.assert_allclose(fa, fb, atol=1e-4)


@pytest.fixture(scope="module")
def procedural_dir(tmp_path_factory, default_body):
    folder = tmp_path_factory.mktemp("procedural")
    assert main(["procedural", "--out", str(folder), "--n", "6", "--seed", "3", "--multi-fraction", "0.3"]) == 0
    return folder


def test_filter_drops_a_clip_with_injected_jitter(tmp_path, procedural_dir, default_body, capsys):
    from motionscope.engine.io import load_motion, save_motion
    from motionscope.engine.stats import clip_stats

    src = tmp_path / "src"
    src.mkdir()
    clean = sorted(procedural_dir.glob("*.npz"))[:3]
    jerks = []
    for path in clean:
        (src / path.name).write_bytes(path.read_bytes())
        m = load_motion(path)
        jerks.append(clip_stats(path.name, m.compute_joints(default_body), range(55), m.fps).mean_jerk_m_s3)
    m = load_motion(clean[0])
    noisy = Motion(
        fps=m.fps,
        global_orient=m.global_orient,
        transl=m.transl,
        betas=m.betas,
        meta=dict(m.meta),
        body_pose=m.body_pose + np.random.default_rng(0).normal(0, 0.03, m.body_pose.shape),
    )
    save_motion(noisy, src / "jittery.npz")
    threshold = 1.5 * max(jerks)
    out = tmp_path / "out"
    assert main(["filter", str(src), "--out", str(out), "--max-jerk", f"{threshold:.3f}", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary == {**summary, "clips": 4, "kept": 3, "dropped": 1}
    rows = {r["file"]: r for r in map(json.loads, (out / "filter.jsonl").read_text().splitlines())}
    assert rows["jittery.npz"]["kept"] is False and "mean jerk" in rows["jittery.npz"]["reasons"][0]
    assert rows["jittery.npz"]["mean_jerk_m_s3"] > threshold
    assert sorted(p.name for p in out.glob("*.npz")) == sorted(p.name for p in clean)
    assert (out / clean[0].name).read_bytes() == clean[0].read_bytes()
    # and by length
    out2 = tmp_path / "out2"
    assert main(["filter", str(src), "--out", str(out2), "--min-seconds", "1000"]) == 0
    assert not list(out2.glob("*.npz"))


def test_stats_json_and_report_for_procedural_and_cmu(tmp_path, procedural_dir, cmu_dir, capsys):
    report = tmp_path / "report.html"
    assert (
        main(
            [
                "stats",
                str(procedural_dir),
                str(cmu_dir),
                "--names",
                "procedural,cmu",
                "--json",
                "--report",
                str(report),
                "--tsne-sample",
                "60",
                "--per-clip",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    proc, cmu = out["datasets"]
    manifest = [json.loads(l) for l in (procedural_dir / "index.jsonl").read_text().splitlines()]
    assert proc["name"] == "procedural" and proc["clips"] == len(manifest) == 6
    assert proc["total_seconds"] == pytest.approx(sum(r["seconds"] for r in manifest), abs=0.01)
    expected_actions = {}
    for r in manifest:
        for label in r["labels"]:
            expected_actions[label] = expected_actions.get(label, 0) + 1
    assert proc["actions"] == expected_actions
    for ds in (proc, cmu):
        h = ds["length_histogram"]
        assert sum(h["counts"]) == ds["clips"] and h["cumulative_fraction"][-1] == pytest.approx(1.0)
        assert h["bin_edges_s"][-1] >= 20
        assert ds["mean_jerk_m_s3"] > 0 and 0 <= ds["foot_skating_ratio"] <= 1
        assert len(ds["tsne_points"]) == ds["tsne_sample"]["taken"] <= 60
        # the dataset jerk pools the clips, weighted by their difference frames
        w = np.array([c["frames"] - 3 for c in ds["per_clip"]])
        j = np.array([c["mean_jerk_m_s3"] for c in ds["per_clip"]])
        assert ds["mean_jerk_m_s3"] == pytest.approx(float((w * j).sum() / w.sum()), rel=1e-4)
    # CMU: four takes at 120 fps, their added T-pose frame left out
    assert cmu["clips"] == 4 and not cmu["failed"]
    frames = {c["file"]: c["frames"] for c in cmu["per_clip"]}
    assert frames["12_01.bvh"] == 524 - 1
    assert all(c["fps"] == 120.0 for c in cmu["per_clip"])
    # procedural motion is smoother than raw mocap differentiated at 120 fps
    assert proc["mean_jerk_m_s3"] < cmu["mean_jerk_m_s3"]
    text = report.read_text()
    assert len(re.findall(r'<img alt="[^"]+" src="data:image/png;base64,', text)) == 4
    assert "procedural" in text and "cmu" in text


def test_measure_fps_compares_cmu_at_the_procedural_rate(tmp_path, cmu_dir, capsys):
    def cmu_jerk(*extra):
        assert main(["stats", str(cmu_dir), "--json", "--tsne-sample", "0", "--per-clip", *extra]) == 0
        out = json.loads(capsys.readouterr().out)
        return out, out["datasets"][0]

    native_out, native = cmu_jerk()
    at30_out, at30 = cmu_jerk("--measure-fps", "30")
    assert native_out["measure_fps"] is None and at30_out["measure_fps"] == 30
    assert all(c["fps"] == 30.0 for c in at30["per_clip"])
    frames = {c["file"]: c["frames"] for c in at30["per_clip"]}
    assert frames["12_01.bvh"] == (524 - 1 - 1) // 4 + 1  # same duration at a quarter of the rate
    assert at30["total_seconds"] == pytest.approx(native["total_seconds"], abs=0.1)
    # capture noise differentiated three times grows like fps^3: at 30 fps CMU jerk is far lower
    assert at30["mean_jerk_m_s3"] < 0.25 * native["mean_jerk_m_s3"]
    assert main(["stats", str(cmu_dir), "--measure-fps", "0"]) == 2
    assert "--measure-fps" in capsys.readouterr().err


def test_stats_and_filter_reject_bad_input(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["stats", str(empty)]) == 2
    assert "no motion files" in capsys.readouterr().err
    assert main(["stats", str(tmp_path / "missing")]) == 2
    (empty / "a.npz").write_bytes(b"not a zip")
    assert main(["stats", str(empty), str(empty), "--names", "one"]) == 2
    assert main(["filter", str(empty), "--out", str(empty)]) == 2
    assert main(["filter", str(empty), "--out", str(tmp_path / "o"), "--max-jerk", "-1"]) == 2


PLUGIN_METRIC = '''
"""A metric of another package: the highest point the body reaches (m)."""
import numpy as np

from motionscope.engine.stats.metrics import Measurement, Metric


def _peak(joints, fps):
    return Measurement(float(np.nanmax(joints[..., 1])) if joints.size else float("nan"))


METRIC = Metric(
    key="peak_height_m",
    name="peak height",
    unit="m",
    short="peak",
    definition="the highest joint over the clip",
    measure=_peak,
    pool=lambda values, weights: float(np.nanmax(values)),
    digits=3,
)
'''


def test_a_metric_is_one_file_that_stats_and_filter_read(tmp_path, procedural_dir, default_body):
    """A metric of another package (one module, named by a ``motionscope.metrics`` entry point)
    shows up in ``stats --json`` per clip and per dataset, in the report, and in ``filter --max``."""
    import subprocess
    import sys

    from motionscope.engine.io import load_motion
    from motionscope.engine.stats.dataset import clip_joints

    plugin = tmp_path / "plugin"
    (plugin / "my_metric-0.1.dist-info").mkdir(parents=True)
    (plugin / "my_metric.py").write_text(PLUGIN_METRIC)
    (plugin / "my_metric-0.1.dist-info" / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: my_metric\nVersion: 0.1\n"
    )
    (plugin / "my_metric-0.1.dist-info" / "entry_points.txt").write_text(
        "[motionscope.metrics]\npeak_height = my_metric:METRIC\n"
    )
    peaks = {
        p.name: float(np.nanmax(clip_joints(load_motion(p), default_body)[0][..., 1]))
        for p in sorted(procedural_dir.glob("*.npz"))
    }
    limit = float(np.median(list(peaks.values())))
    report, out = tmp_path / "report.html", tmp_path / "kept"
    script = (
        "import sys\nfrom motionscope.cli import main\n"
        f"assert main(['stats', {str(procedural_dir)!r}, '--json', '--per-clip', '--tsne-sample', '0',"
        f" '--report', {str(report)!r}]) == 0\n"
        f"sys.exit(main(['filter', {str(procedural_dir)!r}, '--out', {str(out)!r}, '--max', 'peak={limit!r}',"
        " '--json']))\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(plugin), os.environ.get("PYTHONPATH", "")])}
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    stats_out, end = json.JSONDecoder().raw_decode(res.stdout)  # stats' JSON, then filter's
    filter_out = json.loads(res.stdout[end:])
    ds = stats_out["datasets"][0]
    assert ds["peak_height_m"] == pytest.approx(max(peaks.values()), abs=1e-5)  # pooled as the plugin says
    assert {c["file"]: c["peak_height_m"] for c in ds["per_clip"]} == pytest.approx(peaks, abs=1e-5)
    assert ds["mean_jerk_m_s3"] > 0 and ds["foot_skating_ratio"] is not None  # the shipped metrics still there
    html_text = report.read_text()
    assert "<th>peak height (m)</th>" in html_text and "Peak height: the highest joint over the clip." in html_text
    assert filter_out["kept"] == sum(v <= limit for v in peaks.values())
    rows = [json.loads(line) for line in (out / "filter.jsonl").read_text().splitlines()]
    dropped = {r["file"]: r["reasons"] for r in rows if not r["kept"]}
    assert set(dropped) == {name for name, v in peaks.items() if v > limit}
    assert all(reasons[0].startswith("peak height ") and f"m > {limit:g}" in reasons[0] for reasons in dropped.values())


def test_the_shipped_metrics_are_registered_in_order_and_filter_names_them():
    from motionscope.engine.stats import metrics

    found = metrics.available()
    assert list(found)[:2] == ["mean_jerk_m_s3", "foot_skating_ratio"]
    assert metrics.get("jerk") is found["mean_jerk_m_s3"] and metrics.get("foot_skating_ratio").short == "skating"
    with pytest.raises(metrics.MetricError, match="unknown metric 'nope' .*jerk \\(mean_jerk_m_s3\\)"):
        metrics.get("nope")


def test_filter_refuses_an_unknown_metric_or_a_bad_limit(tmp_path, procedural_dir, capsys):
    for bad, message in (("nope=1", "unknown metric 'nope'"), ("jerk", "give METRIC=X"), ("jerk=-1", ">= 0")):
        assert main(["filter", str(procedural_dir), "--out", str(tmp_path / "o"), "--max", bad]) == 2
        assert message in capsys.readouterr().err
