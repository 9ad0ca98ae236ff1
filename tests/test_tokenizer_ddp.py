"""Distributed training: two gloo processes under torchrun follow the loss curve of one
process with the same global batch, and only rank 0 writes the checkpoint."""

from __future__ import annotations

import os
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


def test_two_processes_match_one(tmp_path, default_body):
    data = write_clips(tmp_path / "data" / "shard-0000", 6, frames=40)
    one, two = tmp_path / "one.pt", tmp_path / "two.pt"
    subprocess.run([sys.executable, "-m", "motionscope", *ARGS, "--data", str(data.parent), "--out", str(one),
                    "--threads", "1"], check=True, env=_env(), capture_output=True, timeout=300)
    proc = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
                           "-m", "motionscope", *ARGS, "--data", str(data.parent), "--out", str(two),
                           "--threads", "1"], env=_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    a, b = load_checkpoint(one), load_checkpoint(two)
    assert b.info["processes"] == 2 and a.info["processes"] == 1
    np.testing.assert_allclose(b.info["history"], a.info["history"], rtol=1e-4, atol=1e-6)
    for key, value in a.model.state_dict().items():
        np.testing.assert_allclose(b.model.state_dict()[key].numpy(), value.numpy(), rtol=1e-3, atol=1e-5)
