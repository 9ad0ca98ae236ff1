"""Distributed training: two gloo processes under torchrun follow the loss curve of one
process with the same global batch, and only rank 0 writes the checkpoint."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from motionscope.engine.tokenizer.checkpoint import load_checkpoint
from test_tokenizer_support import write_clips

ARGS = ["tokenizer", "train", "--preset", "tiny", "--steps", "4", "--batch", "4", "--crop", "16",
        "--lr", "3e-3", "--eval-every", "100", "--ckpt-every", "100", "--device", "cpu", "--no-progress"]


def _env():
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    env.pop("WORLD_SIZE", None)
    return env


def _run(cmd: list[str], timeout: float = 600) -> subprocess.CompletedProcess:
    """Run ``cmd`` in its own process group; on a timeout kill the whole group (torchrun's
    workers too, which would otherwise outlive the test)."""
    proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


def test_two_processes_match_one(tmp_path, default_body):
    data = write_clips(tmp_path / "data" / "shard-0000", 6, frames=40)
    one, two = tmp_path / "one.pt", tmp_path / "two.pt"
    single = _run([sys.executable, "-m", "motionscope", *ARGS, "--data", str(data.parent), "--out", str(one),
                   "--threads", "1"])
    assert single.returncode == 0, single.stderr[-3000:]
    proc = _run([sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
                 "-m", "motionscope", *ARGS, "--data", str(data.parent), "--out", str(two), "--threads", "1"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    a, b = load_checkpoint(one), load_checkpoint(two)
    assert b.info["processes"] == 2 and a.info["processes"] == 1
    np.testing.assert_allclose(b.info["history"], a.info["history"], rtol=1e-4, atol=1e-6)
    for key, value in a.model.state_dict().items():
        np.testing.assert_allclose(b.model.state_dict()[key].numpy(), value.numpy(), rtol=1e-3, atol=1e-5)
