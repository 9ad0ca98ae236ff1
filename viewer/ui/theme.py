"""The look: a calm dark theme, a readable UI font (Roboto 16 px) and Font Awesome icons.

Both fonts ship inside the imgui-bundle wheel, so nothing is downloaded. Hours-long rating
sessions are the design case: low-contrast greys for chrome, one blue accent for what is
active, text a little off-white.
"""

from __future__ import annotations

from pathlib import Path

import imgui_bundle
from imgui_bundle import imgui

FONT_SIZE = 16.0
_FONTS = Path(imgui_bundle.__file__).parent / "assets" / "fonts"
UI_FONT = _FONTS / "Roboto" / "Roboto-Regular.ttf"
ICON_FONT = _FONTS / "Font_Awesome_6_Free-Solid-900.otf"

# Font Awesome 6 (solid) code points used by the panels.
ICON_PLAY = "\uf04b"
ICON_PAUSE = "\uf04c"
ICON_STEP_BACK = "\uf048"
ICON_STEP_FORWARD = "\uf051"
ICON_FIRST = "\uf049"
ICON_LAST = "\uf050"
ICON_REPEAT = "\uf363"
ICON_FOLDER_OPEN = "\uf07c"
ICON_EYE = "\uf06e"
ICON_EYE_SLASH = "\uf070"
ICON_WARNING = "\uf071"
ICON_TRASH = "\uf1f8"
ICON_FILE = "\uf15b"
ICON_CAMERA = "\uf030"


def load_fonts(scale: float = 1.0) -> None:
    """Roboto with Font Awesome merged in, as the default font. Call before the first frame."""
    io = imgui.get_io()
    if not UI_FONT.is_file():  # a stripped imgui-bundle build: keep imgui's built-in font
        io.fonts.add_font_default()
        return
    io.fonts.add_font_from_file_ttf(str(UI_FONT), FONT_SIZE)
    if ICON_FONT.is_file():
        cfg = imgui.ImFontConfig()
        cfg.merge_mode = True
        cfg.glyph_min_advance_x = FONT_SIZE  # icons line up as a fixed-width column
        cfg.glyph_offset = imgui.ImVec2(0.0, 1.0)
        io.fonts.add_font_from_file_ttf(str(ICON_FONT), FONT_SIZE * 0.85, cfg)
    style = imgui.get_style()
    style.font_size_base = FONT_SIZE
    style.font_scale_dpi = scale


def _rgba(r: int, g: int, b: int, a: float = 1.0) -> imgui.ImVec4:
    return imgui.ImVec4(r / 255.0, g / 255.0, b / 255.0, a)


def apply_theme(scale: float = 1.0) -> None:
    """Set style sizes and colours (``scale`` > 1 for high-DPI screens)."""
    imgui.style_colors_dark()
    style = imgui.get_style()
    style.window_padding = imgui.ImVec2(10, 8)
    style.frame_padding = imgui.ImVec2(8, 4)
    style.item_spacing = imgui.ImVec2(8, 6)
    style.item_inner_spacing = imgui.ImVec2(6, 4)
    style.scrollbar_size = 12
    style.grab_min_size = 12
    style.window_rounding = 4
    style.child_rounding = 4
    style.frame_rounding = 3
    style.popup_rounding = 4
    style.grab_rounding = 3
    style.tab_rounding = 3
    style.scrollbar_rounding = 6
    style.window_border_size = 1
    style.frame_border_size = 0
    style.window_menu_button_position = imgui.Dir.none

    accent, accent_hi, accent_lo = _rgba(66, 133, 214), _rgba(92, 156, 232), _rgba(52, 104, 170)
    C = imgui.Col_
    colours = {
        C.text: _rgba(222, 224, 228),
        C.text_disabled: _rgba(128, 132, 140),
        C.window_bg: _rgba(30, 32, 36),
        C.child_bg: _rgba(30, 32, 36, 0.0),
        C.popup_bg: _rgba(36, 38, 43, 0.98),
        C.border: _rgba(56, 59, 66),
        C.border_shadow: _rgba(0, 0, 0, 0.0),
        C.frame_bg: _rgba(44, 47, 53),
        C.frame_bg_hovered: _rgba(54, 58, 66),
        C.frame_bg_active: _rgba(62, 67, 77),
        C.title_bg: _rgba(26, 28, 31),
        C.title_bg_active: _rgba(30, 33, 38),
        C.title_bg_collapsed: _rgba(26, 28, 31),
        C.menu_bar_bg: _rgba(24, 26, 29),
        C.scrollbar_bg: _rgba(30, 32, 36, 0.0),
        C.scrollbar_grab: _rgba(70, 74, 82),
        C.scrollbar_grab_hovered: _rgba(86, 91, 101),
        C.scrollbar_grab_active: _rgba(100, 106, 118),
        C.check_mark: accent_hi,
        C.slider_grab: accent,
        C.slider_grab_active: accent_hi,
        C.button: _rgba(50, 54, 61),
        C.button_hovered: _rgba(62, 67, 77),
        C.button_active: accent_lo,
        C.header: _rgba(50, 54, 61),
        C.header_hovered: _rgba(58, 63, 72),
        C.header_active: accent_lo,
        C.separator: _rgba(56, 59, 66),
        C.separator_hovered: accent,
        C.separator_active: accent_hi,
        C.resize_grip: _rgba(0, 0, 0, 0.0),
        C.resize_grip_hovered: accent,
        C.resize_grip_active: accent_hi,
        C.tab: _rgba(30, 33, 38),
        C.tab_hovered: _rgba(58, 63, 72),
        C.tab_selected: _rgba(44, 47, 53),
        C.tab_selected_overline: accent,
        C.tab_dimmed: _rgba(26, 28, 31),
        C.tab_dimmed_selected: _rgba(36, 38, 43),
        C.tab_dimmed_selected_overline: _rgba(56, 59, 66),
        C.docking_preview: _rgba(66, 133, 214, 0.5),
        C.docking_empty_bg: _rgba(20, 21, 24),
        C.table_header_bg: _rgba(40, 43, 48),
        C.table_border_strong: _rgba(56, 59, 66),
        C.table_border_light: _rgba(46, 49, 55),
        C.table_row_bg_alt: _rgba(255, 255, 255, 0.03),
        C.text_selected_bg: _rgba(66, 133, 214, 0.35),
        C.modal_window_dim_bg: _rgba(0, 0, 0, 0.45),
        C.plot_histogram: accent,
    }
    for idx, colour in colours.items():
        style.set_color_(idx, colour)
    if scale != 1.0:
        style.scale_all_sizes(scale)


#: Colours panels use for meaning, not decoration.
ERROR_COLOUR = (0.95, 0.45, 0.42, 1.0)
DIM_TEXT = (0.55, 0.57, 0.61, 1.0)
