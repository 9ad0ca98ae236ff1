"""Load GLSL programs by name from ``motionscope.shaders`` (package data), one file per stage.

Shader files are plain GLSL 3.30 core (``#version 330 core``) written to translate
mechanically to GLSL ES 3.0 for WebGL2 (``to_glsl_es``): no compute shaders, no
``samplerBuffer``, no geometry stages; per-frame data is read with ``texelFetch`` from 2D
float textures. A stage may pull shared snippets with ``#include "name.glsl"`` (one level
is enough; includes may include). The loader expands includes itself and keeps a line map, so
a compile error is reported against the file and line that holds it::

    ShaderError: skinned_mesh.vert:42: error: `foo' undeclared

Programs are cached per context and per (vertex, fragment) pair.
"""

from __future__ import annotations

import re
from functools import lru_cache
from importlib import resources

_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$')
# Driver formats for "source:line": Mesa "0:12(5): error", NVIDIA "0(12) : error",
# AMD/Apple "ERROR: 0:12: ...".
_LINE_PATTERNS = (
    re.compile(r"^\s*\d+:(\d+)\(\d+\):\s*(.*)$"),
    re.compile(r"^\s*\d+\((\d+)\)\s*:\s*(.*)$"),
    re.compile(r"^\s*(?:ERROR|WARNING):\s*\d+:(\d+):\s*(.*)$"),
)


class ShaderError(RuntimeError):
    """A shader failed to load, compile or link; the message names file and line."""


@lru_cache(maxsize=None)
def shader_source(name: str) -> str:
    """The raw text of ``shaders/<name>`` from the installed package data."""
    try:
        return resources.files("motionscope.shaders").joinpath(name).read_text(encoding="utf-8")
    except (FileNotFoundError, OSError):
        available = sorted(
            p.name
            for p in resources.files("motionscope.shaders").iterdir()
            if p.name.endswith((".vert", ".frag", ".glsl"))
        )
        raise ShaderError(f"{name}: no such shader (have: {', '.join(available)})") from None


def expand(name: str, _stack: tuple[str, ...] = ()) -> tuple[str, list[tuple[str, int]]]:
    """Expand ``#include`` lines of shader ``name``.

    Returns the full source and, for each of its lines (0-based), the (file, 1-based line)
    it came from.
    """
    if name in _stack:
        raise ShaderError(f"{_stack[-1]}: include cycle through {name}")
    out: list[str] = []
    line_map: list[tuple[str, int]] = []
    for number, line in enumerate(shader_source(name).splitlines(), start=1):
        match = _INCLUDE.match(line)
        if match:
            sub_text, sub_map = expand(match.group(1), _stack + (name,))
            out.extend(sub_text.splitlines())
            line_map.extend(sub_map)
        else:
            out.append(line)
            line_map.append((name, number))
    return "\n".join(out) + "\n", line_map


def with_defines(
    text: str, line_map: list[tuple[str, int]], name: str, defines: dict[str, object] | None
) -> tuple[str, list[tuple[str, int]]]:
    """An expanded source (and its line map) with ``#define NAME VALUE`` lines after ``#version``."""
    if not defines:
        return text, line_map
    head, _, rest = text.partition("\n")
    extra = [f"#define {k} {v}" for k, v in defines.items()]
    return "\n".join([head, *extra, rest]), line_map[:1] + [(name, 1)] * len(extra) + line_map[1:]


def _locate(message: str, line_map: list[tuple[str, int]], fallback: str) -> str:
    """Rewrite driver error lines into ``file:line: message``."""
    lines = []
    for raw in message.splitlines():
        for pattern in _LINE_PATTERNS:
            match = pattern.match(raw)
            if match:
                index = int(match.group(1)) - 1
                file, line = line_map[index] if 0 <= index < len(line_map) else (fallback, int(match.group(1)))
                lines.append(f"{file}:{line}: {match.group(2)}")
                break
    return "\n".join(lines) if lines else f"{fallback}: {message.strip()}"


def load_program(ctx, vertex: str, fragment: str, defines: dict[str, object] | None = None):
    """Compile and link ``shaders/<vertex>`` + ``shaders/<fragment>`` on ``ctx``.

    Args:
        defines: optional ``#define NAME VALUE`` lines inserted after ``#version`` (the line
            map accounts for them).
    Raises:
        ShaderError: "<file>:<line>: <driver message>" for compile errors, or
            "<vertex> + <fragment>: link failed: ..." for link errors.
    """
    cache = _program_cache(ctx)
    key = (vertex, fragment, tuple(sorted((defines or {}).items())))
    if key in cache:
        return cache[key]
    sources = {}
    maps = {}
    for stage, name in (("vertex", vertex), ("fragment", fragment)):
        sources[stage], maps[stage] = with_defines(*expand(name), name, defines)
    try:
        program = ctx.program(vertex_shader=sources["vertex"], fragment_shader=sources["fragment"])
    except Exception as err:
        message = str(err)
        if "Linker failed" in message:
            detail = " ".join(message.split("=======", 1)[-1].split())
            raise ShaderError(f"{vertex} + {fragment}: link failed: {detail}") from None
        stage = "fragment" if "fragment_shader" in message else "vertex"
        name = fragment if stage == "fragment" else vertex
        body = message.split("=============", 1)[-1]
        raise ShaderError(_locate(body, maps[stage], name)) from None
    cache[key] = program
    return program


def _program_cache(ctx) -> dict:
    # Kept on the context itself so it dies with it (an id()-keyed global could hand a
    # new context the dead programs of an old one at the same address).
    cache = getattr(ctx, "_motionscope_programs", None)
    if cache is None:
        cache = ctx._motionscope_programs = {}
    return cache


def release_programs(ctx) -> None:
    """Release the cached programs of ``ctx``."""
    for program in _program_cache(ctx).values():
        program.release()
    ctx._motionscope_programs = {}


def to_glsl_es(source: str) -> str:
    """Translate an expanded GLSL 3.30 core source to GLSL ES 3.00 (WebGL2).

    The shaders are written so that this is only a header change: the version line and
    default precisions.
    """
    head, _, rest = source.partition("\n")
    if not head.startswith("#version 330"):
        raise ShaderError(f"expected '#version 330 core' as the first line, got {head!r}")
    return "#version 300 es\nprecision highp float;\nprecision highp int;\nprecision highp sampler2D;\n" + rest
