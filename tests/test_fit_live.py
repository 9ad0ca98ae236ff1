"""``engine.fitting.live.LiveFit``: a fit on a worker thread, watched through snapshots."""

from __future__ import annotations

import numpy as np

from motionscope.engine.fitting import LiveFit, fit_joints
from ui_helpers import walking_joints


def test_a_live_fit_publishes_its_records_and_ends_like_a_plain_fit(default_body):
    walk = walking_joints(frames=30)
    live = LiveFit.start(walk.joints, walk.joint_ids, walk.fps, default_body, "default")
    assert live.target.shape == (30, len(live.fit_joint_ids), 3)  # ready before the first iteration
    live.wait()
    assert not live.running and live.error_message == ""
    version, records = live.snapshot()
    assert version >= 1 and len(records["iterations"]) >= 2
    assert records["joints"].shape[1:] == live.target.shape
    plain = fit_joints(walk.joints, walk.joint_ids, walk.fps, default_body, "default")
    assert abs(live.result.mpjpe - plain.mpjpe) < 1e-6
    assert live.snapshot()[0] == version  # nothing new once finished


def test_stop_ends_a_long_fit_and_keeps_its_records(default_body):
    walk = walking_joints(frames=30)
    live = LiveFit.start(walk.joints, walk.joint_ids, walk.fps, default_body, "paper", iterations=100_000)
    while live.snapshot()[1] is None:
        live.wait(0.05)
    live.stop()
    live.wait()
    _, records = live.snapshot()
    assert not live.running and live.result is None and live.error_message == ""
    assert 1 <= len(records["iterations"]) and records["iterations"][-1] < 100_000
    assert np.isfinite(records["losses"]).all()
