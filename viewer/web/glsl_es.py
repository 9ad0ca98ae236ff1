"""The desktop GLSL (``shaders/``) for WebGL2: GLSL 3.30 core -> GLSL ES 3.00, mechanically.

The page draws with the very files the desktop viewer uses. ``translate(name)`` resolves
``#include`` exactly as the desktop loader does (``viewer.programs.expand``), maps the few
desktop-only spellings that have an ES equivalent, refuses the ones that have none (naming
file and line), and swaps the header (``viewer.programs.to_glsl_es``: ``#version 300 es``
and default precisions, which ES fragment shaders need). The server hands the page these
translations (``page_shaders``); nothing is copied by hand. Defines go in as the desktop's
``load_program`` puts them, so a stage built with a define is the desktop's variant.
"""

from __future__ import annotations

import re
from functools import lru_cache

from motionscope.viewer.programs import ShaderError, expand, to_glsl_es, with_defines

#: The programs the page draws with, as the desktop renderer builds them: name -> (vertex
#: stage, fragment stage, defines). The skinned body (``viewer.draw_mesh``), the skeleton's
#: spheres and capsules (``viewer.drawables``), their contact-shadow splats and the ground
#: (``viewer.ground``).
PAGE_PROGRAMS: dict[str, tuple[str, str, dict[str, object]]] = {
    "mesh": ("skinned_mesh.vert", "mesh.frag", {}),
    "spheres": ("spheres.vert", "lit.frag", {}),
    "segments": ("segments.vert", "lit.frag", {}),
    "splat_spheres": ("shadow_splat.vert", "shadow_splat.frag", {"SPHERES": 1}),
    "splat_segments": ("shadow_splat.vert", "shadow_splat.frag", {}),
    "ground": ("ground.vert", "ground.frag", {}),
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
    (
        re.compile(
            r"\b(samplerBuffer|isamplerBuffer|usamplerBuffer|sampler1D\w*|samplerCubeArray\w*|sampler2DRect\w*)\b"
        ),
        "sampler type not in GLSL ES 3.00 (use a 2D texture and texelFetch)",
    ),
    (re.compile(r"\b(double|dvec[234]|dmat[234](x[234])?)\b"), "double precision is not in GLSL ES 3.00"),
    (re.compile(r"\bgl_(ClipDistance|CullDistance|PrimitiveID|Layer|ViewportIndex)\b"), "built-in not in GLSL ES 3.00"),
    (
        re.compile(r"\b(EmitVertex|EndPrimitive|imageLoad|imageStore|atomicAdd|barrier)\b"),
        "geometry/compute/image functions are not in GLSL ES 3.00",
    ),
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
                line = code_new + line[len(code) :]
                code = code_new
        out.append(line)
    return to_glsl_es("\n".join(out) + "\n")


def stage_key(name: str, defines: dict[str, object] | None = None) -> str:
    """The name the page knows a translated stage by: the file, then its defines."""
    return name + "".join(f"+{k}={v}" for k, v in sorted((defines or {}).items()))


@lru_cache(maxsize=None)
def _translate(name: str, defines: tuple[tuple[str, object], ...]) -> str:
    text, line_map = with_defines(*expand(name), name, dict(defines))
    return translate_source(text, line_map, name)


def translate(name: str, defines: dict[str, object] | None = None) -> str:
    """``shaders/<name>`` with its includes expanded (and ``defines`` after the version line,
    as the desktop loader puts them), as GLSL ES 3.00 source."""
    return _translate(name, tuple(sorted((defines or {}).items())))


def page_programs() -> dict[str, dict[str, str]]:
    """The programs the page links: name -> {"vertex": stage key, "fragment": stage key}."""
    return {name: {"vertex": stage_key(v, d), "fragment": stage_key(f, d)} for name, (v, f, d) in PAGE_PROGRAMS.items()}


def page_shaders() -> dict[str, str]:
    """Every stage the page uses: stage key -> GLSL ES 3.00 source."""
    out = {}
    for vertex, fragment, defines in PAGE_PROGRAMS.values():
        for stage in (vertex, fragment):
            out[stage_key(stage, defines)] = translate(stage, defines)
    return out
