"""What every rating page asks for once, before any motion: the desktop's shaders in GLSL ES
(``glsl_es``), the constants the desktop renderer draws with ("look"), and its unit meshes.
Everything here is read from the desktop modules that define it, so the page cannot drift.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from motionscope.engine.skeleton import SMPLX_PARENTS
from motionscope.viewer import draw_mesh, drawables, ground, renderer
from motionscope.viewer.gpu_data import splat_quad, unit_capsule, uv_sphere
from motionscope.viewer.scene import BODY_COLORS, XRAY_ALPHA, Scene
from motionscope.viewer.web import glsl_es


@lru_cache(maxsize=1)
def shaders() -> dict:
    """``/api/shaders``: the programs, their GLSL ES sources, and the look."""
    return {"programs": glsl_es.page_programs(), "sources": glsl_es.page_shaders(), "look": look()}


def look() -> dict:
    """The desktop renderer's constants the page needs to draw as it does."""
    proxy = draw_mesh.SHADOW_PROXY_RADIUS
    head, head_radius = draw_mesh.SHADOW_PROXY_HEAD
    return {
        "background": list(Scene.background),  # the renderer's scene (``motionscope render``)
        "key_light_view": list(renderer.KEY_LIGHT_VIEW),
        "ground": {
            "base": list(ground.BASE_COLOR),
            "line": list(ground.LINE_COLOR),
            "cell": ground.CELL,
            "fade_min_radius": ground.FADE_MIN_RADIUS,
            "fade_per_distance": ground.FADE_PER_DISTANCE,
        },
        "shadow": {
            "radius_scale": drawables.SHADOW_RADIUS_SCALE,
            "strength": drawables.SHADOW_STRENGTH,
            "falloff": drawables.SHADOW_FALLOFF,
        },
        # the body's shadow is cast by capsules along its bones (parent joint, joint, radius) and a head sphere
        "shadow_proxy": {
            "bones": [[SMPLX_PARENTS[j], j, proxy[j]] for j in sorted(proxy)],
            "head": [head, head_radius],
        },
        "xray_alpha": XRAY_ALPHA,
        # the rating screen's colours: motion A (left) is the first body, B (right) the second
        "body_colors": [list(BODY_COLORS[0]), list(BODY_COLORS[1])],
    }


@lru_cache(maxsize=1)
def primitives() -> bytes:
    """``/api/primitives``: the desktop's unit sphere, capsule and shadow-splat quad
    (``viewer.gpu_data``), little-endian: uint32 counts (sphere vertices, sphere indices,
    capsule vertices, capsule indices, splat corners, splat indices), then sphere positions
    f32x3, sphere indices u32, capsule offsets f32x3, capsule t f32, capsule indices u32,
    splat corners f32x2, splat indices u32."""
    sv, sf = uv_sphere()
    co, ct, cf = unit_capsule()
    qc, qf = splat_quad()
    counts = np.array([len(sv), sf.size, len(co), cf.size, len(qc), qf.size], "<u4")
    return b"".join(
        [
            counts.tobytes(),
            sv.astype("<f4").tobytes(),
            sf.astype("<u4").tobytes(),
            co.astype("<f4").tobytes(),
            ct.astype("<f4").tobytes(),
            cf.astype("<u4").tobytes(),
            qc.astype("<f4").tobytes(),
            qf.astype("<u4").tobytes(),
        ]
    )
