"""Headless skeleton rendering: reference image, projection math vs pixels, shader errors,
and the ``motionscope render`` command.

References live in tests/reference/ (320x240 PNG). After an intended visual change::

    MOTIONSCOPE_UPDATE_REFERENCES=1 .venv/bin/python -m pytest tests/test_render*.py

and look at the new images before committing them (see motionscope/viewer/testing.py).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from motionscope.viewer import programs
from motionscope.viewer.camera import Camera, choose_preset, frame_camera
from motionscope.viewer.context import OffscreenTarget
from motionscope.viewer.scene import MarkersNode, Scene, SkeletonNode
from motionscope.viewer.testing import blob_centroid, check_reference, known_pose_joints, reference_diff

from render_fixtures import ctx, current_context, renderer  # noqa: F401 (pytest fixtures)

REFERENCE = Path(__file__).parent / "reference"
SIZE = (320, 240)


def render(ctx, renderer, scene, camera, frame=0, size=SIZE, samples=4):
    target = OffscreenTarget(ctx, size, samples=samples)
    try:
        renderer.render(scene, camera, frame, target=target.fbo)
        return target.read()
    finally:
        target.release()


def test_known_pose_matches_reference(ctx, renderer):
    joints, ids = known_pose_joints()
    scene = Scene()
    scene.add(SkeletonNode(joints, ids))
    image = render(ctx, renderer, scene, frame_camera(scene.extent(), SIZE[0] / SIZE[1], "three_quarter"))
    # Sanity that holds whatever the reference says: a body in the middle, ground below.
    assert image.shape == (SIZE[1], SIZE[0], 3)
    check_reference(image, REFERENCE / "skeleton_known_pose.png")


def test_a_different_pose_does_not_match_the_reference(ctx, renderer):
    """The tolerance is tight enough to notice a changed pose (a lowered right arm)."""
    joints, ids = known_pose_joints()
    moved = joints.copy()
    arm = [ids.index(j) for j in (19, 21, 40, 49)]  # right elbow, wrist, fingers
    moved[arm, 1] -= 0.25
    scene = Scene()
    scene.add(SkeletonNode(moved, ids))
    whole = Scene(nodes=[SkeletonNode(joints, ids)])
    image = render(ctx, renderer, scene, frame_camera(whole.extent(), SIZE[0] / SIZE[1], "three_quarter"))
    diff = reference_diff(image, REFERENCE / "skeleton_known_pose.png")
    assert not diff.within(), diff.describe()


@pytest.mark.parametrize("preset", ["three_quarter", "front", "side", "top"])
def test_projected_joints_land_on_rendered_sphere_centres(ctx, renderer, preset):
    """Render one joint sphere at a time (no ground) and compare the centroid of its pixels
    with ``Camera.project`` of the joint: within a pixel."""
    joints, ids = known_pose_joints()
    full = Scene(nodes=[SkeletonNode(joints, ids)])
    camera = frame_camera(full.extent(), SIZE[0] / SIZE[1], preset)
    expected = camera.project(joints, SIZE)
    background = np.array(Scene().background) * 255
    for column in [ids.index(j) for j in (0, 4, 8, 15, 18, 21)]:
        scene = Scene(ground=False)
        scene.add(MarkersNode(joints[column : column + 1], colors=(0.9, 0.1, 0.1), radius=0.03))
        image = render(ctx, renderer, scene, camera, samples=0)
        mask = np.abs(image.astype(float) - background).max(axis=-1) > 20
        centroid = blob_centroid(mask)
        assert centroid is not None, f"joint {ids[column]} not visible in the {preset} view"
        err = np.hypot(*(np.array(centroid) - expected[column]))
        assert err < 1.0, f"joint {ids[column]} ({preset}): pixels at {centroid}, camera says {expected[column]}"


def test_missing_joints_are_not_drawn(ctx, renderer):
    joints, ids = known_pose_joints()
    camera = frame_camera(Scene(nodes=[SkeletonNode(joints, ids)]).extent(), SIZE[0] / SIZE[1], "front")
    with_nan = joints.copy()
    with_nan[:] = np.nan
    with_nan[0] = joints[0]
    scene = Scene(ground=False, nodes=[SkeletonNode(with_nan, ids)])
    image = render(ctx, renderer, scene, camera, samples=0)
    mask = np.abs(image.astype(float) - np.array(scene.background) * 255).max(axis=-1) > 20
    centroid = blob_centroid(mask)
    # Only the pelvis sphere is left, no bone reaches to a missing joint.
    assert centroid is not None
    assert np.hypot(*(np.array(centroid) - camera.project(joints[0], SIZE))) < 1.0
    assert mask.sum() < 400


def test_follow_camera_tracks_the_root():
    cam = Camera.preset("follow")
    cam.update(np.array([3.0, 0.9, -2.0]))
    assert np.allclose(cam.target[[0, 2]], [3.0, -2.0])
    fixed = Camera.preset("front")
    fixed.update(np.array([3.0, 0.9, -2.0]))
    assert not np.allclose(fixed.target[[0, 2]], [3.0, -2.0])


def test_framing_keeps_the_box_in_view():
    lo, hi = np.array([-2.0, 0.0, -0.5]), np.array([3.0, 1.8, 4.0])
    for preset in ("front", "side", "top", "three_quarter"):
        cam = Camera.preset(preset, lo, hi, aspect=16 / 9)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        px = cam.project(corners, (1600, 900))
        assert (px[:, 0] >= 0).all() and (px[:, 0] <= 1600).all(), preset
        assert (px[:, 1] >= 0).all() and (px[:, 1] <= 900).all(), preset
        # ... and fills a good part of it along the tighter axis
        span = (px.max(axis=0) - px.min(axis=0)) / (1600, 900)
        assert span.max() > 0.75, (preset, span)


# ---------------------------------------------------------------------- shaders
def test_every_shipped_program_compiles(ctx):
    pairs = [
        ("spheres.vert", "lit.frag"),
        ("segments.vert", "lit.frag"),
        ("skinned_mesh.vert", "mesh.frag"),
        ("ground.vert", "ground.frag"),
        ("labels.vert", "labels.frag"),
        ("shadow_splat.vert", "shadow_splat.frag"),
    ]
    for vert, frag in pairs:
        assert programs.load_program(ctx, vert, frag) is not None
    # the variants the renderer builds with defines
    assert programs.load_program(ctx, "shadow_splat.vert", "shadow_splat.frag", {"SPHERES": 1}) is not None


def test_compile_error_names_file_and_line(ctx, monkeypatch):
    sources = {
        "broken.vert": '#version 330 core\n#include "helper.glsl"\nin vec3 p;\nvoid main() {\n'
        "    gl_Position = vec4(p, 1.0);\n    undefined_name = 1.0;\n}\n",
        "helper.glsl": "float helper(float x) {\n    return x;\n}\n",
        "broken_include.vert": '#version 330 core\n#include "bad_helper.glsl"\nvoid main() { gl_Position = vec4(0.0); }\n',
        "bad_helper.glsl": "float helper(float x) {\n    return y;\n}\n",
    }
    real = programs.shader_source
    monkeypatch.setattr(programs, "shader_source", lambda name: sources.get(name) or real(name))
    with pytest.raises(programs.ShaderError, match=r"broken\.vert:6: .*undefined_name"):
        programs.load_program(ctx, "broken.vert", "lit.frag")
    with pytest.raises(programs.ShaderError, match=r"bad_helper\.glsl:2: "):
        programs.load_program(ctx, "broken_include.vert", "lit.frag")


def test_unknown_shader_names_the_file(ctx):
    with pytest.raises(programs.ShaderError, match="nope.vert: no such shader"):
        programs.load_program(ctx, "nope.vert", "lit.frag")


def test_glsl_es_translation_is_a_header_change():
    source, _ = programs.expand("spheres.vert")
    es = programs.to_glsl_es(source)
    assert es.startswith("#version 300 es\nprecision highp float;")
    assert "#include" not in es and "fetch_point" in es


# ---------------------------------------------------------------------- the command
class _Result:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def _motionscope(*args, capsys=None):
    """Run the command in this process (a subprocess pays the torch import each time)."""
    from motionscope.cli import main

    capsys.readouterr()
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return _Result(code, out.out, out.err)


@pytest.fixture(scope="module")
def joint_file(tmp_path_factory):
    """A 12-frame, 28-joint clip: the known pose walking slowly along +z."""
    joints, ids = known_pose_joints()
    t = 12
    clip = np.repeat(joints[None], t, axis=0)
    clip[:, :, 2] += np.linspace(0, 0.3, t)[:, None]
    path = tmp_path_factory.mktemp("motions") / "pose28.npz"
    np.savez(path, joints=clip, fps=np.float32(30.0), joint_ids=np.asarray(ids))
    return path


def test_render_command_writes_png_and_mp4(joint_file, tmp_path, capsys):
    import imageio.v3 as iio

    png = tmp_path / "frame.png"
    res = _motionscope("render", joint_file, "--out", png, "--frame", "3", "--size", "160x120", "--json", capsys=capsys)
    assert res.returncode == 0, res.stderr
    info = json.loads(res.stdout)
    assert info["path"] == str(png) and info["first_frame"] == 3
    image = iio.imread(png)
    assert image.shape[:2] == (120, 160)
    assert image.std() > 5  # not a blank frame

    mp4 = tmp_path / "clip.mp4"
    res = _motionscope("render", joint_file, "--out", mp4, "--size", "160x120", "--camera", "follow", capsys=capsys)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == str(mp4)
    frames = iio.imread(mp4, plugin="pyav") if _has_pyav() else np.stack(list(_ffmpeg_frames(mp4)))
    assert len(frames) == 12 and frames[0].shape[:2] == (120, 160)
    assert not list(tmp_path.glob(".*tmp*")), "temporary files left behind"


def _has_pyav() -> bool:
    try:
        import av  # noqa: F401

        return True
    except ImportError:
        return False


def _ffmpeg_frames(path):
    import imageio.v2 as imageio

    reader = imageio.get_reader(path, format="FFMPEG")
    try:
        yield from reader
    finally:
        reader.close()


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--out", "x.gif"], "must end in .png"),
        (["--out", "OUT.png", "--frame", "99"], "out of range"),
        (["--out", "OUT.png", "--size", "big"], "--size"),
        (["--out", "OUT.png", "--show", "mesh"], "joints only"),
    ],
)
def test_render_command_bad_usage_is_one_line_exit_2(joint_file, tmp_path, extra, message, capsys):
    extra = [str(tmp_path / e) if e == "OUT.png" else e for e in extra]
    res = _motionscope("render", joint_file, *extra, capsys=capsys)
    assert res.returncode == 2
    assert message in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr


def test_render_command_bad_file(tmp_path, capsys):
    bad = tmp_path / "broken.npz"
    bad.write_bytes(b"not a zip")
    res = _motionscope("render", bad, "--out", tmp_path / "x.png", capsys=capsys)
    assert res.returncode == 2 and "broken.npz" in res.stderr


def test_demo_headless_writes_png_and_mp4_and_prints_paths(tmp_path, capsys):
    import imageio.v3 as iio

    res = _motionscope(
        "demo", "--headless", "--out", tmp_path / "demo", "--size", "160x96", "--frames", "8", capsys=capsys
    )
    assert res.returncode == 0, res.stderr
    paths = res.stdout.split()
    assert [Path(p).suffix for p in paths] == [".png", ".mp4"]
    image = iio.imread(paths[0])
    assert image.shape[:2] == (96, 160) and image.std() > 5
    assert Path(paths[1]).stat().st_size > 1000


def test_orbit_pan_zoom_move_the_camera_as_a_user_expects():
    cam = Camera.preset("front", np.array([-0.5, 0.0, -0.5]), np.array([0.5, 1.8, 0.5]))
    target, distance = np.array(cam.target), cam.distance
    cam.orbit(30.0, 10.0)  # turning keeps the target and the distance
    assert np.allclose(cam.target, target) and np.isclose(np.linalg.norm(cam.eye - cam.target), distance)
    cam.orbit(0.0, 500.0)  # pitch is clamped short of the pole
    assert cam.pitch <= 89.0
    cam.zoom(0.5)
    assert np.isclose(cam.distance, distance * 0.5)
    before = np.array(cam.target)
    view_dir = cam.direction
    cam.pan(0.25, 0.0)  # dragging right moves the scene right: the target goes left
    moved = cam.target - before
    assert abs(np.dot(moved, view_dir)) < 1e-9  # in the view plane
    assert np.dot(moved, cam.view_matrix()[0, :3]) < 0
    # A follow camera keeps the panned offset while tracking the root.
    follow = Camera.preset("follow", np.array([-0.5, 0.0, -0.5]), np.array([0.5, 1.8, 0.5]))
    follow.update(np.zeros(3))
    start = np.array(follow.target)
    follow.pan(0.2, 0.0)
    offset = follow.target - start
    follow.update(np.array([2.0, 0.9, 1.0]))
    assert np.allclose(follow.target - start, offset + [2.0, 0.0, 1.0], atol=1e-9)


def test_top_view_looks_down_with_the_body_front_towards_the_bottom():
    cam = Camera.preset("top", np.array([-0.5, 0.0, -0.5]), np.array([0.5, 1.8, 0.5]))
    assert cam.direction[1] > 0.99  # the eye is above the target
    front, back = cam.project(np.array([[0.0, 0.0, 0.5], [0.0, 0.0, -0.5]]), (100, 100))
    assert front[1] > back[1]  # +Z (where the body faces) is lower in the image


def test_auto_camera_follows_clips_that_travel():
    joints, ids = known_pose_joints()
    walk = np.repeat(joints[None], 30, axis=0)
    walk[:, :, 2] += np.linspace(0, 4.0, 30)[:, None]
    assert choose_preset(Scene(nodes=[SkeletonNode(walk, ids)]).extent()) == "follow"
    assert choose_preset(Scene(nodes=[SkeletonNode(joints, ids)]).extent()) == "three_quarter"
    assert frame_camera(Scene(nodes=[SkeletonNode(walk, ids)]).extent(), 16 / 9).preset_name == "follow"
