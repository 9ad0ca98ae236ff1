"""Shared fixtures. Real data only: the CMU clips come from ../shared/data/cmu or from the
directory named by MOTIONSCOPE_CMU_DIR, the 57 more CMU takes on two skeletons (cmu31/, ccrig/)
from ../shared/data/cmu_more or MOTIONSCOPE_CMU_MORE_DIR; tests that need them skip with the
reason when absent."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import torch

REPO_ROOT = Path(__file__).resolve().parent.parent

# Tests run on 2-core machines; MOTIONSCOPE_TEST_THREADS lets a busy machine use fewer.
torch.set_num_threads(int(os.environ.get("MOTIONSCOPE_TEST_THREADS", "2")))


def _cmu_dir() -> Path | None:
    env = os.environ.get("MOTIONSCOPE_CMU_DIR")
    candidates = [Path(env)] if env else []
    candidates.append(REPO_ROOT.parent / "shared" / "data" / "cmu")
    for c in candidates:
        if c.is_dir() and any(c.glob("*.bvh")):
            return c
    return None


def _cmu_more_dir() -> Path | None:
    env = os.environ.get("MOTIONSCOPE_CMU_MORE_DIR")
    candidates = [Path(env)] if env else []
    candidates.append(REPO_ROOT.parent / "shared" / "data" / "cmu_more")
    for c in candidates:
        if (c / "cmu31").is_dir() and (c / "ccrig").is_dir() and any((c / "ccrig").glob("*.bvh")):
            return c
    return None


@pytest.fixture(scope="session")
def cmu_more_dir() -> Path:
    """Folder with cmu31/ (CMU's skeleton) and ccrig/ (a Character Creator rig) BVH takes (skips
    when missing)."""
    d = _cmu_more_dir()
    if d is None:
        pytest.skip(
            "more CMU takes not found: set MOTIONSCOPE_CMU_MORE_DIR or provide ../shared/data/cmu_more "
            "(with cmu31/ and ccrig/)"
        )
    return d


@pytest.fixture(scope="session")
def cmu_dir() -> Path:
    """Folder with the CMU BVH samples (skips when missing)."""
    d = _cmu_dir()
    if d is None:
        pytest.skip("CMU samples not found: set MOTIONSCOPE_CMU_DIR or provide ../shared/data/cmu")
    return d


@pytest.fixture(scope="session")
def default_body():
    """The procedural default body (``motionscope.defaults.load_body_model()``), loaded once.

    Generated into the cache folder on first use (``$MOTIONSCOPE_CACHE`` or
    ``~/.cache/motionscope``); float32, 10 betas.
    """
    from motionscope.defaults import load_body_model

    return load_body_model()


@pytest.fixture(scope="session")
def tiny_tokenizer():
    """A ``MotionTokenizer`` of the tiny preset with fixed random weights: for screens and
    tools that need a tokenizer but not a good one (independent of any trained file)."""
    from motionscope.engine.tokenizer import FSQAE, PRESETS, MotionTokenizer
    from motionscope.engine.tokenizer.checkpoint import TokenizerCheckpoint
    from motionscope.engine.tokenizer.representation import Normalizer

    torch.manual_seed(0)
    model = FSQAE(PRESETS["tiny"]).eval()
    return MotionTokenizer(
        TokenizerCheckpoint(model, Normalizer.identity(), 30.0, "tiny", "tiny-test", root="velocity")
    )
