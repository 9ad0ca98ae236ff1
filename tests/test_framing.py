"""Framing: ``camera.frame_camera`` keeps a motion inside its view at every frame, for every
preset, aspect and link, and a scene's ``extent`` says what the renderer will follow."""

from __future__ import annotations

import numpy as np
import pytest

from motionscope.viewer.camera import (
    CAMERA_CHOICES,
    FLESH_PAD_HI,
    FLESH_PAD_LO,
    Camera,
    Extent,
    choose_preset,
    frame_camera,
)
from motionscope.viewer.scene import Scene, SkeletonNode
from motionscope.viewer.testing import known_pose_joints

ASPECTS = (16 / 9, 500 / 860, 0.35, 3.0)


def travelling(frames: int = 120, distance: float = 6.0, turn: bool = True) -> np.ndarray:
    """(T, J, 3) the known pose walking ``distance`` m along +Z, then (``turn``) sideways."""
    joints, _ = known_pose_joints()
    out = np.repeat(joints[None], frames, axis=0).astype(np.float64)
    s = np.linspace(0.0, 1.0, frames)
    out[:, :, 2] += distance * np.minimum(s, 0.6)[:, None] / 0.6
    if turn:
        out[:, :, 0] += 3.0 * np.maximum(s - 0.6, 0.0)[:, None] / 0.4
    return out


def flesh_corners(points: np.ndarray) -> np.ndarray:
    """(8, 3) the corners of a frame's joint box grown by the flesh around the joints."""
    finite = points[np.all(np.isfinite(points), axis=1)]
    lo, hi = finite.min(axis=0) - FLESH_PAD_LO, finite.max(axis=0) + FLESH_PAD_HI
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def assert_inside_every_frame(cam: Camera, joints: np.ndarray, roots: np.ndarray, aspect: float, what: str):
    size = (int(round(900 * aspect)), 900)
    for t in range(joints.shape[0]):
        cam.update(roots[t])
        px = cam.project(flesh_corners(joints[t]), size)
        inside = (px[:, 0] >= 0) & (px[:, 0] <= size[0]) & (px[:, 1] >= 0) & (px[:, 1] <= size[1])
        assert inside.all(), f"{what}: frame {t} leaves the {size[0]}x{size[1]} view: {px[~inside]}"


def test_extent_of_points_has_each_frames_box_and_root():
    joints, ids = known_pose_joints()
    walk = travelling(20)
    walk[5] = np.nan  # every joint missing
    walk[7, 0] = np.nan  # root missing: the frame's mean instead
    e = Extent.of_points(walk)
    assert e.lo.shape == e.hi.shape == e.roots.shape == (20, 3)
    assert np.allclose(e.lo[3], walk[3].min(axis=0)) and np.allclose(e.hi[3], walk[3].max(axis=0))
    assert np.isnan(e.lo[5]).all() and np.isnan(e.roots[5]).all()
    assert np.allclose(e.roots[7], walk[7, 1:].mean(axis=0))
    assert np.allclose(e.roots[3], walk[3, 0])
    # A scene's extent follows what its renderer follows (Scene.root).
    scene = Scene(nodes=[SkeletonNode(walk.astype(np.float32), ids)])
    se = scene.extent()
    for t in (0, 3, 7, 19):
        assert np.allclose(se.roots[t], scene.root(t), atol=1e-6)


@pytest.mark.parametrize("aspect", ASPECTS)
@pytest.mark.parametrize("preset", CAMERA_CHOICES)
def test_a_travelling_clip_stays_in_view_at_every_frame(preset, aspect):
    walk = travelling()
    e = Extent.of_points(walk, ground=0.0)
    cam = frame_camera(e, aspect, preset)
    assert cam.preset_name == preset and cam.follow == (preset == "follow")
    assert_inside_every_frame(cam, walk, e.roots, aspect, f"{preset} at aspect {aspect:.2f}")


@pytest.mark.parametrize("aspect", ASPECTS)
def test_follow_fills_the_view_and_a_fixed_preset_shows_the_whole_path(aspect):
    walk = travelling()
    e = Extent.of_points(walk)
    size = (int(round(900 * aspect)), 900)
    follow = frame_camera(e, aspect, "follow")
    fixed = frame_camera(e, aspect, "three_quarter")
    heights = []
    for cam in (follow, fixed):
        cam.update(e.roots[60])
        px = cam.project(walk[60], size)
        heights.append(px[:, 1].max() - px[:, 1].min())
    assert heights[0] > 1.5 * heights[1]  # following, the body is large
    assert heights[0] > 0.3 * min(size[1], size[0] * 1.2)  # and uses the view
    assert choose_preset(e) == "follow"
    assert frame_camera(e, aspect).preset_name == "follow"


def test_linked_views_frame_the_union_and_each_follows_its_own_root():
    here = travelling(90, distance=1.0, turn=False)
    far = travelling(90) + (10.0, 0.3, -4.0)  # elsewhere, higher, travelling
    a, b = Extent.of_points(here, ground=0.0), Extent.of_points(far, ground=0.0)
    for preset in ("three_quarter", "follow", "side", "top"):
        for aspect in (640 / 720, 500 / 860):
            cam = frame_camera([a, b], aspect, preset)
            for joints, e, what in ((here, a, "view A"), (far, b, "view B")):
                view = Camera()
                view.assign(cam)
                assert_inside_every_frame(view, joints, e.roots, aspect, f"{what}, linked, {preset}")
    assert choose_preset([a, b]) == "follow"  # one of them travels


def test_angles_are_kept_and_a_static_clip_gets_the_three_quarter_view():
    joints, _ = known_pose_joints()
    still = np.repeat(joints[None], 10, axis=0)
    e = Extent.of_points(still)
    assert choose_preset(e) == "three_quarter"
    cam = frame_camera(e, 1.0, "follow", angles=(200.0, -20.0))
    assert (cam.yaw, cam.pitch, cam.follow) == (200.0, -20.0, True)
    assert_inside_every_frame(cam, still, e.roots, 1.0, "orbited follow view")
    d = cam.to_dict()
    assert d["preset"] == "follow" and len(d["target"]) == 3 and d["distance"] == pytest.approx(cam.distance)


def test_frames_without_points_or_roots_and_empty_views():
    walk = travelling(40)
    walk[10:15] = np.nan
    e = Extent.of_points(walk)
    cam = frame_camera(e, 16 / 9, "follow")
    ok = np.isfinite(walk).all(axis=(1, 2))
    assert_inside_every_frame(cam, walk[ok], e.roots[ok], 16 / 9, "clip with a gap")
    empty = Extent.of_points(np.full((5, 3, 3), np.nan))
    assert empty.empty
    cam = frame_camera(empty, 16 / 9)  # nothing to show: a standing person's box at the origin
    assert cam.distance > 1.0 and np.all(np.isfinite(cam.target))
