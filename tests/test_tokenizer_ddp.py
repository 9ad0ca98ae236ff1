"""Distributed training: two gloo processes under torchrun follow the loss curve of one
process with the same global batch, and only rank 0 writes the checkpoint."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from motionscope.engine.tokenizer.checkpoint import load_checkpoint
from test_tokenizer_support import write_clips

ARGS = [
    "tokenizer",
    "train",
    "--preset",
    "tiny",
    "--steps",
    "4",
    "--batch",
    "4",
    "--crop",
    "16",
    "--lr",
    "3e-3",
    "--eval-every",
    "100",
    "--ckpt-every",
    "100",
    "--device",
    "cpu",
    "--no-progress",
]

# One machine, so everything stays on loopback: the rendezvous store, the MASTER_ADDR the
# workers are given (torchrun's default is the host's FQDN, which a sandbox may not resolve or
# reach) and gloo's own sockets (by default gloo binds the address the hostname resolves to).
TORCHRUN = [
    sys.executable,
    "-m",
    "torch.distributed.run",
    "--nnodes",
    "1",
    "--nproc_per_node",
    "2",
    "--rdzv-backend",
    "c10d",
    "--rdzv-endpoint",
    "127.0.0.1:0",
    "--local-addr",
    "127.0.0.1",
]
RUN_LIMIT_S = 300  # each run takes ~10 s here; the limit only bounds a hang


def _env() -> dict[str, str]:
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", GLOO_SOCKET_IFNAME="lo", PYTHONFAULTHANDLER="1")
    for key in ("WORLD_SIZE", "RANK", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT"):
        env.pop(key, None)
    return env


def _descendants(pid: int) -> list[int]:
    """Every live process below ``pid``, from /proc. torchrun starts each worker in a session
    of its own, so killing torchrun's process group would not reach them."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            parent = int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(parent, []).append(int(stat.parent.name))
    found, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.append(child)
            todo.append(child)
    return found


def _signal_all(pids: list[int], sig: signal.Signals) -> None:
    for pid in pids:
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            pass


def _run(cmd: list[str], log_dir: Path, name: str) -> subprocess.CompletedProcess:
    """Run ``cmd`` with its output in files (a worker that outlived its parent would hold a pipe
    open and block the test for ever). Past ``RUN_LIMIT_S`` every process of the run gets
    SIGABRT, so faulthandler writes each one's Python stack into the log, then SIGKILL, and the
    test fails with the log's tail: a hang in CI says where it hung."""
    out_path, err_path = log_dir / f"{name}.out", log_dir / f"{name}.err"
    with open(out_path, "w") as out, open(err_path, "w") as err:
        proc = subprocess.Popen(cmd, env=_env(), stdin=subprocess.DEVNULL, stdout=out, stderr=err)
        try:
            proc.wait(timeout=RUN_LIMIT_S)
        except subprocess.TimeoutExpired:
            tree = [proc.pid, *_descendants(proc.pid)]
            _signal_all(tree, signal.SIGABRT)
            time.sleep(3)
            _signal_all([proc.pid, *_descendants(proc.pid), *tree], signal.SIGKILL)
            proc.wait()
            pytest.fail(f"{name} did not finish in {RUN_LIMIT_S} s; its stderr ends:\n{err_path.read_text()[-6000:]}")
    return subprocess.CompletedProcess(cmd, proc.returncode, out_path.read_text(), err_path.read_text())


def test_two_processes_match_one(tmp_path, default_body):
    data = write_clips(tmp_path / "data" / "shard-0000", 6, frames=40)
    one, two = tmp_path / "one.pt", tmp_path / "two.pt"
    single = _run(
        [sys.executable, "-m", "motionscope", *ARGS, "--data", str(data.parent), "--out", str(one), "--threads", "1"],
        tmp_path,
        "single",
    )
    assert single.returncode == 0, single.stderr[-3000:]
    proc = _run(
        [
            *TORCHRUN,
            "--rdzv-id",
            uuid.uuid4().hex,
            "-m",
            "motionscope",
            *ARGS,
            "--data",
            str(data.parent),
            "--out",
            str(two),
            "--threads",
            "1",
        ],
        tmp_path,
        "torchrun",
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    a, b = load_checkpoint(one), load_checkpoint(two)
    assert b.info["processes"] == 2 and a.info["processes"] == 1
    np.testing.assert_allclose(b.info["history"], a.info["history"], rtol=1e-4, atol=1e-6)
    for key, value in a.model.state_dict().items():
        np.testing.assert_allclose(b.model.state_dict()[key].numpy(), value.numpy(), rtol=1e-3, atol=1e-5)
