"""The moderngl imgui renderer: texture protocol, vertex layout, projection, clipping."""

from __future__ import annotations

import numpy as np
import pytest
from imgui_bundle import imgui

from motionscope.viewer.context import OffscreenTarget, create_headless_context
from motionscope.viewer.ui.imgui_renderer import ImguiRenderer

W, H = 320, 200


@pytest.fixture
def gl():
    ctx = create_headless_context()
    context = imgui.create_context()
    io = imgui.get_io()
    io.set_ini_filename(None)
    io.display_size = imgui.ImVec2(W, H)
    renderer = ImguiRenderer(ctx)
    target = OffscreenTarget(ctx, (W, H), samples=0)
    yield ctx, renderer, target
    renderer.shutdown()
    imgui.destroy_context(context)
    target.release()
    ctx.release()


def frame(renderer, target, body) -> np.ndarray:
    imgui.get_io().delta_time = 1 / 60
    imgui.new_frame()
    body()
    imgui.render()
    target.fbo.use()
    target.fbo.clear(0.0, 0.0, 0.0, 1.0)
    renderer.render(imgui.get_draw_data(), target.fbo)
    return target.read()


def test_font_atlas_is_created_through_the_texture_protocol(gl):
    ctx, renderer, target = gl
    assert imgui.get_io().backend_flags & imgui.BackendFlags_.renderer_has_textures

    def body():
        imgui.set_next_window_pos(imgui.ImVec2(0, 0))
        imgui.set_next_window_size(imgui.ImVec2(W, H))
        imgui.begin("t", None, imgui.WindowFlags_.no_decoration)
        imgui.text("The quick brown fox 0123456789")
        imgui.end()

    frame(renderer, target, body)
    image = frame(renderer, target, body)
    textures = list(imgui.get_platform_io().textures)
    assert textures and all(t.status == imgui.ImTextureStatus.ok for t in textures)
    assert all(t.tex_id in renderer._textures for t in textures)
    # Text was rasterised from the atlas: bright glyph pixels in the first text line only.
    text_rows = image[4:30].max(axis=2)
    assert (text_rows > 150).sum() > 100
    assert image[60:190, 5:315].max() < 80  # window background under the text: no stray glyphs


def test_growing_the_atlas_updates_the_texture(gl):
    ctx, renderer, target = gl

    def body(size):
        def draw():
            imgui.set_next_window_pos(imgui.ImVec2(0, 0))
            imgui.set_next_window_size(imgui.ImVec2(W, H))
            imgui.begin("t", None, imgui.WindowFlags_.no_decoration)
            imgui.push_font(None, size)
            imgui.text("Glyphs @#%&")
            imgui.pop_font()
            imgui.end()

        return draw

    small = frame(renderer, target, body(13))
    for size in (30, 48, 64):  # new sizes bake new glyphs: WantUpdates (or a recreate)
        image = frame(renderer, target, body(size))
        assert all(t.status == imgui.ImTextureStatus.ok for t in imgui.get_platform_io().textures)
    # The 64 px text covers many more bright pixels than the 13 px one.
    bright = lambda img: int((img[5:195, 5:315].max(axis=2) > 150).sum())  # noqa: E731
    assert bright(image) > 4 * bright(small) > 0


def test_colours_positions_and_clip_rects(gl):
    ctx, renderer, target = gl

    def body():
        dl = imgui.get_foreground_draw_list()
        # ImU32 is ABGR: pure red, then half-transparent green over black.
        dl.add_rect_filled((10, 20), (60, 50), 0xFF0000FF)
        dl.add_rect_filled((100, 20), (150, 50), 0x8000FF00)
        dl.push_clip_rect((200, 20), (230, 50), False)
        dl.add_rect_filled((180, 10), (300, 90), 0xFFFF0000)  # blue, clipped to 200..230 x 20..50
        dl.pop_clip_rect()

    image = frame(renderer, target, body)
    # Top-left origin, y down, straight alpha blending, normalised u8 colours.
    assert tuple(image[35, 30]) == (255, 0, 0)
    assert abs(int(image[35, 125, 1]) - 128) <= 2 and image[35, 125, 0] == 0
    assert tuple(image[35, 215]) == (0, 0, 255)
    assert image[15, 215].max() == 0 and image[60, 215].max() == 0 and image[35, 190].max() == 0


def test_user_textures_draw_with_imgui_image(gl):
    ctx, renderer, target = gl
    tex = ctx.texture((4, 4), 4, np.tile(np.array([20, 200, 90, 255], np.uint8), 16).tobytes())
    ref = renderer.register_texture(tex)

    def body():
        imgui.set_next_window_pos(imgui.ImVec2(0, 0))
        imgui.begin("t", None, imgui.WindowFlags_.no_decoration)
        imgui.image(ref, imgui.ImVec2(64, 64))
        imgui.end()

    frame(renderer, target, body)
    image = frame(renderer, target, body)
    assert np.abs(image[40, 40].astype(int) - (20, 200, 90)).max() <= 2
    renderer.unregister_texture(tex)
    tex.release()


def test_shutdown_releases_textures_and_a_new_renderer_rebuilds_them(gl):
    ctx, renderer, target = gl

    def body():
        imgui.set_next_window_pos(imgui.ImVec2(0, 0))
        imgui.begin("t", None, imgui.WindowFlags_.no_decoration)
        imgui.text("hello")
        imgui.end()

    frame(renderer, target, body)
    renderer.shutdown()
    assert all(t.status == imgui.ImTextureStatus.destroyed or t.tex_id == 0 for t in imgui.get_platform_io().textures)
    fresh = ImguiRenderer(ctx)
    try:
        frame(fresh, target, body)
        image = frame(fresh, target, body)
        assert (image.max(axis=2) > 150).sum() > 20
    finally:
        fresh.shutdown()


def test_solid_rectangles_cleared_instead_of_drawn_give_the_same_pixels(gl, monkeypatch):
    """Large opaque backgrounds are written with scissored clears (a software-rasterizer
    speed-up): the image must be exactly what drawing them gives, in drawing order, with the
    clip rect applied and the depth buffer (the 3D views') untouched."""
    from motionscope.viewer.ui import imgui_renderer

    ctx, renderer, target = gl

    def body():
        imgui.set_next_window_pos(imgui.ImVec2(150, 10))
        imgui.set_next_window_size(imgui.ImVec2(160, 180))
        # rounded corners: the background is a nine-slice over baked corner texels, whose
        # middle quads are cleared and whose slanted rims are drawn in the strips around them
        imgui.push_style_var(imgui.StyleVar_.window_rounding, 6.0)
        imgui.begin("panel")  # title bar + opaque background: solid rectangles
        imgui.pop_style_var()
        imgui.text("Some text over it")
        imgui.button("A button")
        imgui.end()
        dl = imgui.get_foreground_draw_list()
        dl.add_rect_filled((10, 20), (120, 90), 0xFF3050A0)  # solid: cleared
        dl.add_rect_filled((30, 40), (100, 120), 0x8000FF00)  # translucent, over it
        dl.add_rect_filled((20, 130), (120, 190), 0xFF2080F0, 6.0)  # rounded: drawn
        dl.push_clip_rect((40, 150), (80, 170), False)
        dl.add_rect_filled((0, 100), (140, 200), 0xFFFFFFFF)  # solid, clipped
        dl.pop_clip_rect()

    def render(clear_solids: bool):
        monkeypatch.setattr(imgui_renderer, "_MIN_CLEAR_AREA", 1024 if clear_solids else float("inf"))
        frame(renderer, target, body)  # the first frame lays the window out
        imgui.get_io().delta_time = 1 / 60
        imgui.new_frame()
        body()
        imgui.render()
        target.fbo.use()
        target.fbo.clear(0.0, 0.0, 0.0, 1.0, depth=0.25)
        renderer.render(imgui.get_draw_data(), target.fbo)
        depth = np.frombuffer(target.fbo.read(attachment=-1, components=1, dtype="f4"), np.float32)
        return target.read(), depth

    found = []
    original = imgui_renderer.ImguiRenderer._solid_rects
    monkeypatch.setattr(
        imgui_renderer.ImguiRenderer, "_solid_rects", lambda self, *a: found.append(original(self, *a)) or found[-1]
    )
    drawn, drawn_depth = render(clear_solids=False)
    cleared, cleared_depth = render(clear_solids=True)
    solids = [rect for by_texture in found[-1].values() for rect, _, _ in by_texture.values()]
    assert (10, 20, 120, 90) in solids and (0, 100, 140, 200) in solids  # the fast path was taken
    assert len(solids) >= 3  # and the window's own background too
    assert any(strips for by_texture in found[-1].values() for _, _, strips in by_texture.values())
    assert not any(r[:2] == (20, 130) for r in solids)  # a rounded one is drawn, not cleared
    np.testing.assert_array_equal(cleared, drawn)
    assert tuple(cleared[160, 60]) == (255, 255, 255) and cleared[140, 60].max() < 255  # clipped
    assert cleared[60, 60, 1] > cleared[30, 15, 1]  # the translucent green still lies on top
    np.testing.assert_array_equal(cleared_depth, drawn_depth)
    np.testing.assert_allclose(cleared_depth, 0.25, atol=1e-6)  # 24-bit depth: 0.25 to within a step


def test_fill_paints_only_what_neither_the_views_nor_opaque_ui_cover(gl):
    """The app clears the whole target to the 3D views' background and lets the UI paint the
    dock's colour around the views: the result must be what clearing everything but the
    views to that colour, then drawing the UI, gives."""
    ctx, renderer, target = gl
    view = (20, 30, 140, 150)  # x0, y0, x1, y1 from the top-left

    def body():
        imgui.set_next_window_pos(imgui.ImVec2(170, 10))
        imgui.set_next_window_size(imgui.ImVec2(120, 100))
        imgui.begin("panel")
        imgui.text("text")
        imgui.end()

    def render(use_fill: bool):
        frame(renderer, target, body)  # lay the window out
        imgui.get_io().delta_time = 1 / 60
        imgui.new_frame()
        body()
        imgui.render()
        target.fbo.use()
        target.fbo.clear(0.2, 0.4, 0.6, 1.0)  # "the views' background"
        if not use_fill:
            for x0, y0, x1, y1 in (
                (0, 0, W, view[1]),
                (0, view[3], W, H),
                (0, view[1], view[0], view[3]),
                (view[2], view[1], W, view[3]),
            ):
                target.fbo.clear(1.0, 0.0, 0.0, 1.0, viewport=(x0, H - y1, x1 - x0, y1 - y0))
        renderer.render(imgui.get_draw_data(), target.fbo, fill=((1.0, 0.0, 0.0), [view]) if use_fill else None)
        return target.read()

    expected, filled = render(False), render(True)
    np.testing.assert_array_equal(filled, expected)
    assert tuple(filled[100, 80]) == (51, 102, 153)  # inside the view: untouched
    assert tuple(filled[190, 10]) == (255, 0, 0)  # around it: the fill colour
    assert tuple(filled[60, 230]) != (255, 0, 0)  # under the window: the window's background
