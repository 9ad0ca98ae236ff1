"""Reference images per drawable (body mesh, markers + error lines + axes, labels, two
viewports side by side), GPU skinning against the CPU body model, and the upload-once rule.

Regenerate references after an intended visual change (then look at them)::

    MOTIONSCOPE_UPDATE_REFERENCES=1 .venv/bin/python -m pytest tests/test_render*.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from motionscope.engine.motion import Motion
from motionscope.viewer.body import body_mesh_node
from motionscope.viewer.camera import Camera
from motionscope.viewer.context import OffscreenTarget
from motionscope.viewer.camera import frame_camera
from motionscope.viewer.motion_scene import motion_scene, place_ground
from motionscope.viewer.renderer import layout_viewports
from motionscope.viewer.scene import AxesNode, LabelsNode, LinesNode, MarkersNode, Scene, SkeletonNode
from motionscope.viewer.testing import check_reference, image_diff, known_pose_joints

from render_fixtures import ctx, current_context, renderer  # noqa: F401 (pytest fixtures)

REFERENCE = Path(__file__).parent / "reference"
SIZE = (320, 240)


def draw(ctx, renderer, views, size=SIZE, samples=4):
    """views: [(scene, camera, viewport or None)] -> (H, W, 3) image."""
    target = OffscreenTarget(ctx, size, samples=samples)
    try:
        for scene, camera, viewport in views:
            renderer.render(scene, camera, 0, viewport=viewport, target=target.fbo)
        return target.read()
    finally:
        target.release()


def posed_motion(frames: int = 1) -> Motion:
    """A fixed SMPL-X pose: one arm lowered, the other bent forward, a step."""
    pose = np.zeros((frames, 21, 3), np.float32)
    pose[:, 0, 0] = -0.5  # left hip flexed
    pose[:, 3, 0] = 0.7  # left knee bent
    pose[:, 1, 0] = 0.2  # right hip back
    pose[:, 15, 2] = -1.2  # left shoulder down
    pose[:, 16, 2] = 0.5  # right shoulder a little down
    pose[:, 18, 1] = 1.2  # right elbow bent
    pose[:, 11, 1] = 0.3  # spine3 twist
    orient = np.tile(np.array([[0.0, 0.4, 0.0]], np.float32), (frames, 1))
    return Motion(
        fps=30, global_orient=orient, body_pose=pose.reshape(frames, 63), transl=np.zeros((frames, 3), np.float32)
    )


@pytest.fixture(scope="module")
def body_scene(default_body):
    scene = Scene()
    scene.add(body_mesh_node(default_body, posed_motion()))
    place_ground(scene)
    return scene


def test_body_mesh_reference(ctx, renderer, body_scene):
    camera = frame_camera(body_scene.extent(), SIZE[0] / SIZE[1], "three_quarter")
    image = draw(ctx, renderer, [(body_scene, camera, None)])
    check_reference(image, REFERENCE / "body_mesh.png")


def test_ground_sits_under_the_feet(body_scene):
    """A zero-translation clip has its feet far below y = 0: the floor goes to the soles."""
    node = body_scene.nodes[0]
    lowest_vertex = node.rest_vertices[:, 1].min()  # zero pose: about the rest soles
    assert body_scene.ground_height < -0.5
    assert abs(body_scene.ground_height - lowest_vertex) < 0.06


def test_gpu_skinning_matches_the_body_model(ctx, renderer, default_body):
    """The silhouette skinned on the GPU covers the same pixels as the CPU body model's
    vertices (BodyModel.forward) rasterised with the same camera."""
    from PIL import Image, ImageDraw

    motion = posed_motion()
    node = body_mesh_node(default_body, motion)
    scene = Scene(ground=False, nodes=[node])
    camera = frame_camera(scene.extent(), SIZE[0] / SIZE[1], "front")
    image = draw(ctx, renderer, [(scene, camera, None)], samples=0)
    gpu_mask = np.abs(image.astype(float) - np.array(scene.background) * 255).max(axis=-1) > 12

    with torch.no_grad():
        out = default_body(
            global_orient=torch.as_tensor(motion.global_orient),
            body_pose=torch.as_tensor(motion.body_pose),
            transl=torch.as_tensor(motion.transl),
            return_verts=True,
        )
    px = camera.project(out.vertices[0].numpy(), SIZE)
    canvas = Image.new("L", SIZE, 0)
    pen = ImageDraw.Draw(canvas)
    for tri in node.faces:
        pen.polygon([tuple(p) for p in px[tri]], fill=255)
    cpu_mask = np.asarray(canvas) > 0
    assert cpu_mask.sum() > 2000  # the body covers a good part of the image
    # PIL fills polygon edges that GL's rasteriser leaves out, so compare up to one pixel:
    # what one silhouette has beyond a one-pixel band around the other.
    from scipy.ndimage import binary_dilation

    stray = (gpu_mask & ~binary_dilation(cpu_mask)) | (cpu_mask & ~binary_dilation(gpu_mask))
    assert stray.sum() <= 0.003 * (gpu_mask | cpu_mask).sum(), f"{stray.sum()} pixels differ by more than 1 px"


def fit_debug_scene():
    """Target joints (green markers), predicted joints (a skeleton) and the error vectors."""
    target, ids = known_pose_joints()
    rng = np.random.default_rng(3)
    predicted = target + rng.normal(0, 0.03, target.shape).astype(np.float32)
    predicted[ids.index(21)] += (0.12, -0.05, 0.0)  # the right wrist is badly off
    scene = Scene()
    scene.add(SkeletonNode(predicted, ids, color=(0.55, 0.58, 0.66), joint_radius=0.02, bone_radius=0.011))
    scene.add(MarkersNode(target, colors=(0.15, 0.72, 0.35), radius=0.022))
    scene.add(LinesNode.error_vectors(target, predicted, ramp_length=0.10, radius=0.005))
    scene.add(AxesNode(origin=(-0.6, 0.0, -0.3), length=0.3))
    return scene


def test_markers_and_error_lines_reference(ctx, renderer):
    scene = fit_debug_scene()
    camera = frame_camera(scene.extent(), SIZE[0] / SIZE[1], "front")
    image = draw(ctx, renderer, [(scene, camera, None)])
    check_reference(image, REFERENCE / "markers_error_lines.png")


def test_error_line_colour_follows_its_length(ctx, renderer):
    """A long error vector is drawn red, a short one green (colour ramp in the shader)."""
    a = np.array([[-0.3, 1.0, 0.0], [0.3, 1.0, 0.0]], np.float32)
    b = a + np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]], np.float32)
    b[0, 1] -= 0.012  # 1.2 cm: green
    b[1, 1] -= 0.30  # 30 cm: red (ramp ends at 10 cm)
    scene = Scene(ground=False, nodes=[LinesNode.error_vectors(a, b, ramp_length=0.10, radius=0.02)])
    camera = Camera.preset("front", np.array([-0.5, 0.6, -0.1]), np.array([0.5, 1.1, 0.1]), SIZE[0] / SIZE[1])
    image = draw(ctx, renderer, [(scene, camera, None)], samples=0).astype(int)
    left, right = camera.project(np.array([[-0.3, 0.994, 0.0], [0.3, 0.85, 0.0]]), SIZE).astype(int)
    green = image[left[1], left[0]]
    red = image[right[1], right[0]]
    assert green[1] > green[0] and green[1] > green[2], green
    assert red[0] > red[1] + 60 and red[0] > red[2] + 60, red


def test_labels_reference(ctx, renderer):
    joints, ids = known_pose_joints()
    skeleton = SkeletonNode(joints, ids)
    scene = Scene(nodes=[skeleton, LabelsNode.joint_names(skeleton, [15, 20, 21, 7, 8])])
    camera = frame_camera(scene.extent(), SIZE[0] / SIZE[1], "front")
    image = draw(ctx, renderer, [(scene, camera, None)])
    check_reference(image, REFERENCE / "labels.png")
    # The text really is there: compared with the same view without labels, pixels change
    # next to each labelled joint.
    plain = draw(ctx, renderer, [(Scene(nodes=[skeleton]), camera, None)])
    changed = np.abs(image.astype(int) - plain.astype(int)).max(axis=-1) > 60
    for j in (15, 20, 21):
        x, y = camera.project(joints[ids.index(j)], SIZE).astype(int)
        assert changed[max(y - 12, 0) : y + 4, x : x + 40].sum() > 15, f"no label text next to joint {j}"


def test_two_viewports_side_by_side_reference(ctx, renderer, body_scene):
    left = fit_debug_scene()
    views = []
    for scene, vp in zip((left, body_scene), layout_viewports("side-by-side", SIZE, 2), strict=True):
        views.append((scene, frame_camera(scene.extent(), vp[2] / vp[3], "three_quarter"), vp))
    image = draw(ctx, renderer, views)
    check_reference(image, REFERENCE / "two_viewports.png")
    # Drawing the right view does not touch the left one: the left half equals a render
    # of the left scene alone into the same viewport.
    alone = draw(ctx, renderer, views[:1])
    half = SIZE[0] // 2
    assert image_diff(image[:, :half], alone[:, :half]).changed_fraction == 0.0
    assert image_diff(image[:, half:], alone[:, half:]).changed_fraction > 0.3


def test_render_side_by_side_command(tmp_path, capsys, default_body):
    from motionscope.cli import main
    from motionscope.engine.io import save_motion

    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    save_motion(posed_motion(4), a)
    joints, ids = known_pose_joints()
    save_motion(Motion(fps=30, joints=np.repeat(joints[None], 4, axis=0), joint_ids=ids), b)
    out = tmp_path / "pair.png"
    assert main(["render", str(a), str(b), "--out", str(out), "--layout", "side-by-side", "--size", "320x120"]) == 0
    import imageio.v3 as iio

    image = iio.imread(out)
    assert image.shape[:2] == (120, 320)
    # Each column shows its own body: both halves have plenty of non-background pixels.
    bg = np.array(Scene().background) * 255
    for half in (image[:, :160], image[:, 160:]):
        assert (np.abs(half[..., :3] - bg).max(axis=-1) > 40).mean() > 0.02


# ---------------------------------------------------------------------- upload once
def test_frames_change_by_uniform_without_reupload(ctx, renderer):
    joints, ids = known_pose_joints()
    clip = np.repeat(joints[None], 40, axis=0)
    clip[:, :, 0] += np.linspace(0, 0.6, 40)[:, None]
    node = SkeletonNode(clip, ids)
    scene = Scene(nodes=[node])
    camera = frame_camera(scene.extent(), SIZE[0] / SIZE[1], "front")
    target = OffscreenTarget(ctx, SIZE, samples=0)
    try:
        renderer.render(scene, camera, 0, target=target.fbo)
        first = target.read()
        drawable = renderer.drawable(node)
        renderer.render(scene, camera, 39, target=target.fbo)
        last = target.read()
        assert renderer.drawable(node) is drawable  # same GPU data, only the frame uniform changed
        assert image_diff(first, last).changed_fraction > 0.005
        renderer.render(scene, camera, 500, target=target.fbo)  # past the end: holds the last frame
        assert image_diff(target.read(), last).changed_fraction == 0.0
        node.data[:, :, 0] -= 0.3
        node.touch()
        renderer.render(scene, camera, 39, target=target.fbo)
        assert renderer.drawable(node) is not drawable  # re-uploaded after touch()
    finally:
        target.release()


def test_motion_scene_overlays_several_motions(default_body):
    joints, ids = known_pose_joints()
    joint_motion = Motion(fps=20, joints=joints[None], joint_ids=ids)
    scene = motion_scene([posed_motion(), joint_motion], default_body)
    kinds = [type(n).__name__ for n in scene.nodes]
    assert kinds == ["BodyMeshNode", "SkeletonNode"]
    assert scene.fps == 30


def test_a_20000_frame_clip_is_one_upload_and_every_frame_lands_right(ctx, renderer):
    """Per-frame data of a long clip spans many texture rows; frames at the start, middle
    and end must all read their own positions."""
    frames = 20000
    angle = np.linspace(0, 2 * np.pi, frames, endpoint=False)
    points = np.stack([0.8 * np.cos(angle), 1.0 + 0.3 * np.sin(3 * angle), 0.8 * np.sin(angle)], axis=1)
    node = MarkersNode(points[:, None, :].astype(np.float32), colors=(0.9, 0.1, 0.1), radius=0.03)
    scene = Scene(ground=False, nodes=[node])
    camera = Camera.preset("three_quarter", np.array([-1.0, 0.6, -1.0]), np.array([1.0, 1.4, 1.0]), SIZE[0] / SIZE[1])
    target = OffscreenTarget(ctx, SIZE, samples=0)
    bg = np.array(scene.background) * 255
    try:
        for f in (0, 4095, 7777, 19999):
            renderer.render(scene, camera, f, target=target.fbo)
            mask = np.abs(target.read().astype(float) - bg).max(axis=-1) > 20
            ys, xs = np.nonzero(mask)
            assert xs.size, f"frame {f}: marker not drawn"
            expected = camera.project(points[f], SIZE)
            assert np.hypot(xs.mean() + 0.5 - expected[0], ys.mean() + 0.5 - expected[1]) < 1.0, f
        assert renderer.drawable(node).texture.nbytes >= frames * 16
    finally:
        target.release()


def test_contact_shadow_darkens_only_the_ground_under_a_caster_and_fades_with_height(ctx, renderer):
    """The shadow gathered in the view's alpha darkens the ground: never brightens it, is
    darkest for a caster touching the floor, much weaker half a metre up, and none at all
    without casters; the picture stays opaque RGB."""
    from motionscope.viewer.renderer import Renderer

    def scene_with_sphere(height: float) -> Scene:  # a short horizontal bone, pelvis to hip
        node = SkeletonNode(np.array([[[-0.05, height, 0.0], [0.05, height, 0.0]]], np.float32), (0, 1))
        node.joint_radius = node.bone_radius = 0.08
        return Scene(nodes=[node])

    camera = Camera(target=(0.0, 0.0, 0.0), distance=2.0, pitch=-35.0)
    plain = Renderer(ctx, shadows=False)
    try:

        def darkening(height: float) -> np.ndarray:
            scene = scene_with_sphere(height)
            lit = draw(ctx, renderer, [(scene, camera, None)], samples=0).astype(float)
            unlit = draw(ctx, plain, [(scene, camera, None)], samples=0).astype(float)
            return (unlit - lit).mean(axis=-1)

        touching, lifted = darkening(0.08), darkening(0.6)
        assert touching.min() > -1.0 and lifted.min() > -1.0  # only ever darker
        assert touching.max() > 40.0  # a visible contact shadow
        assert lifted.max() < 0.5 * touching.max()  # fading with height
        assert (touching > 5.0).sum() > 200  # a soft blob, not a speck
        empty = draw(ctx, renderer, [(Scene(), camera, None)], samples=0)
        assert np.array_equal(empty, draw(ctx, plain, [(Scene(), camera, None)], samples=0))
    finally:
        plain.release()
