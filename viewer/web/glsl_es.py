"""The desktop GLSL (``shaders/``) for WebGL2: GLSL 3.30 core -> GLSL ES 3.00, mechanically.

The page draws with the very files the desktop viewer uses. ``translate(name)`` resolves
``#include`` exactly as the desktop loader does (``viewer.programs.expand``), maps the few
desktop-only spellings that have an ES equivalent, refuses the ones that have none (naming
file and line), and swaps the header (``viewer.programs.to_glsl_es``: ``#version 300 es``
and default precisions, which ES fragment shaders need). The server hands the page these
translations (``page_shaders``); nothing is copied by hand.
"""

from __future__ import annotations

import re
from functools import lru_cache

from motionscope.viewer.programs import ShaderError, expand, to_glsl_es

#: The programs the page draws with: name -> (vertex stage, fragment stage). The skeleton is
#: spheres (joints) and capsules (bones) lit like the desktop's; the ground carries the same
#: grid and contact shadow, whose casters are drawn with ``shadow.frag``.
PAGE_PROGRAMS: dict[str, tuple[str, str]] = {
    "spheres": ("spheres.vert", "lit.frag"),
    "segments": ("segments.vert", "lit.frag"),
    "spheres_shadow": ("spheres.vert", "shadow.frag"),
    "segments_shadow": ("segments.vert", "shadow.frag"),
    "ground": ("ground.vert", "ground.frag"),
}

# Desktop spellings with an exact ES 3.00 equivalent: (pattern, replacement, why).
_MAPPED = (
    (re.compile(r"\btexture2D\s*\("), "texture(", "GLSL 1.x sampling function"),
    (re.compile(r"\btexelFetch2D\s*\("), "texelFetch(", "EXT_gpu_shader4 spelling"),
    (re.compile(r"\bnoperspective\s+"), "", "ES has no noperspective (smooth is the default)"),
)
# Desktop constructs ES 3.00 cannot express: refused with file and line, so a shader edit
# that would break the web page fails the tests, not a rater's browser.
_REFUSED = (
    (re.compile(r"\b(samplerBuffer|isamplerBuffer|usamplerBuffer|sampler1D\w*|samplerCubeArray\w*|sampler2DRect\w*)\b"),
     "sampler type not in GLSL ES 3.00 (use a 2D texture and texelFetch)"),
    (re.compile(r"\b(double|dvec[234]|dmat[234](x[234])?)\b"), "double precision is not in GLSL ES 3.00"),
    (re.compile(r"\bgl_(ClipDistance|CullDistance|PrimitiveID|Layer|ViewportIndex)\b"), "built-in not in GLSL ES 3.00"),
    (re.compile(r"\b(EmitVertex|EndPrimitive|imageLoad|imageStore|atomicAdd|barrier)\b"),
     "geometry/compute/image functions are not in GLSL ES 3.00"),
    (re.compile(r"^\s*#\s*extension\b"), "extensions differ between desktop GL and WebGL2"),
    (re.compile(r"\blayout\s*\([^)]*\b(std430|binding|index)\b"), "layout qualifier not in GLSL ES 3.00"),
    (re.compile(r"\bgl_FragColor\b"), "GLSL 1.x output (declare an `out vec4`)"),
)


def translate_source(text: str, line_map: list[tuple[str, int]], name: str = "shader") -> str:
    """Translate an include-expanded GLSL 3.30 source (with its line map from ``expand``)."""
    lines = text.splitlines()
    if not lines or not lines[0].startswith("#version 330"):
        raise ShaderError(f"{name}:1: expected '#version 330 core' as the first line")
    out = [lines[0]]
    for index, line in enumerate(lines[1:], start=1):
        code = line.split("//", 1)[0]
        for pattern, why in _REFUSED:
            if pattern.search(code):
                file, number = line_map[index] if index < len(line_map) else (name, index + 1)
                raise ShaderError(f"{file}:{number}: cannot translate to GLSL ES 3.00: {why}")
        for pattern, replacement, _why in _MAPPED:
            code_new = pattern.sub(replacement, code)
            if code_new != code:
                line = code_new + line[len(code):]
                code = code_new
        out.append(line)
    return to_glsl_es("\n".join(out) + "\n")


@lru_cache(maxsize=None)
def translate(name: str) -> str:
    """``shaders/<name>`` with its includes expanded, as GLSL ES 3.00 source."""
    text, line_map = expand(name)
    return translate_source(text, line_map, name)


#: The ground's wide contact-shadow penumbra, when the ground shader samples a blurred copy
#: (``u_shadow_soft``): the desktop renderer's separable blur of the shadow texture.
BLUR_PROGRAM = ("fullscreen.vert", "blur.frag")


def page_programs() -> dict[str, tuple[str, str]]:
    """The programs the page links: ``PAGE_PROGRAMS``, plus ``blur`` when the ground uses it."""
    programs = dict(PAGE_PROGRAMS)
    if "u_shadow_soft" in expand("ground.frag")[0]:
        programs["blur"] = BLUR_PROGRAM
    return programs


def page_shaders() -> dict[str, str]:
    """Every stage the page uses: file name -> GLSL ES 3.00 source."""
    stages = sorted({stage for pair in page_programs().values() for stage in pair})
    return {stage: translate(stage) for stage in stages}
