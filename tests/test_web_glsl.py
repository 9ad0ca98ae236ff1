"""The page draws with the desktop's shaders: every stage it uses translates to GLSL ES 3.00,
validates as such, and is exactly what the server hands the page."""

from __future__ import annotations

import shutil
import subprocess
import warnings

import pytest

from motionscope.viewer.programs import ShaderError, expand, with_defines
from motionscope.viewer.web import glsl_es

GLSLANG = shutil.which("glslangValidator")
#: (file, defines) of every stage the page compiles
PAGE_STAGES = sorted(
    {(stage, tuple(sorted(defines.items()))) for v, f, defines in glsl_es.PAGE_PROGRAMS.values() for stage in (v, f)}
)


def validate_es(source: str, stage: str, tmp_path) -> subprocess.CompletedProcess:
    if GLSLANG is None:
        pytest.skip("glslangValidator not installed (Debian: glslang-tools, in scripts/setup.sh)")
    f = tmp_path / f"shader.{stage}"
    f.write_text(source)
    return subprocess.run([GLSLANG, str(f)], capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("name,defines", PAGE_STAGES, ids=[glsl_es.stage_key(n, dict(d)) for n, d in PAGE_STAGES])
def test_every_page_stage_translates_and_validates_as_glsl_es(name, defines, tmp_path):
    es = glsl_es.translate(name, dict(defines))
    lines = es.splitlines()
    assert lines[0] == "#version 300 es"
    assert "precision highp float;" in lines[1:4]
    assert "#include" not in es and "core" not in lines[0]
    # the desktop source, includes and defines put in by the desktop loader, is all there:
    # nothing copied by hand
    desktop, _ = with_defines(*expand(name), name, dict(defines))
    body = [line for line in desktop.splitlines()[1:] if line.strip()]
    assert all(line in lines for line in body)
    result = validate_es(es, name.rsplit(".", 1)[1], tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr


def test_the_validator_really_checks_es_rules(tmp_path):
    # desktop GLSL converts int to float implicitly; GLSL ES 3.00 does not
    src = "#version 300 es\nprecision highp float;\nout vec4 c;\nvoid main() { float x = 1; c = vec4(x); }\n"
    assert validate_es(src, "frag", tmp_path).returncode != 0


def test_desktop_only_constructs_are_mapped_or_refused_with_file_and_line():
    src = "#version 330 core\nuniform sampler2D t;\nout vec4 c;\nnoperspective in vec2 uv;\nvoid main() { c = texture2D(t, uv); }\n"
    line_map = [("a.frag", i + 1) for i in range(5)]
    es = glsl_es.translate_source(src, line_map, "a.frag")
    assert "texture(t, uv)" in es and "noperspective" not in es
    bad = "#version 330 core\n// fine\nuniform samplerBuffer data;\n"
    with pytest.raises(ShaderError, match=r"^inc\.glsl:7: cannot translate.*sampler"):
        glsl_es.translate_source(bad, [("a.vert", 1), ("a.vert", 2), ("inc.glsl", 7)], "a.vert")
    with pytest.raises(ShaderError, match="double"):
        glsl_es.translate_source("#version 330 core\ndouble x;\n", [("b.vert", 1), ("b.vert", 2)], "b.vert")
    with pytest.raises(ShaderError, match="#version 330"):
        glsl_es.translate_source("#version 450\n", [("c.vert", 1)], "c.vert")


def test_the_page_receives_exactly_the_translations(tmp_path):
    pytest.importorskip("httpx")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from starlette.testclient import TestClient
    from motionscope.viewer.web.server import create_app
    from web_fixtures import make_store

    path, tokens = make_store(tmp_path / "s.db", n_items=1, frames=5)
    with TestClient(create_app(path)) as client:
        got = client.get("/api/shaders", headers={"Authorization": f"Bearer {tokens['ann']}"}).json()
    assert got["programs"] == glsl_es.page_programs()
    assert got["sources"] == {glsl_es.stage_key(n, dict(d)): glsl_es.translate(n, dict(d)) for n, d in PAGE_STAGES}
    # the desktop's programs for a body, a skeleton, their contact shadows and the ground
    assert {
        "skinned_mesh.vert",
        "mesh.frag",
        "ground.frag",
        "ground.vert",
        "lit.frag",
        "segments.vert",
        "spheres.vert",
        "shadow_splat.vert",
        "shadow_splat.vert+SPHERES=1",
    } <= set(got["sources"])
