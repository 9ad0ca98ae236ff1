#!/usr/bin/env bash
# Lint, format check and type check: what .ci/run runs before the tests (configuration in
# pyproject.toml: [tool.ruff], [tool.mypy]). Needs the set-up (scripts/setup.sh installs ruff
# and mypy with the test extras). `ruff format .` fixes what the format check finds.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
BIN="$ROOT/.venv/bin"
status=0
echo "[lint] ruff check" >&2
"$BIN/ruff" check . || status=1
echo "[lint] ruff format --check" >&2
"$BIN/ruff" format --check . || status=1
# mypy checks motionscope.engine as it is installed. pyproject maps that name onto engine/
# (package-dir), which mypy cannot follow through the editable install's import hook, so a
# folder of links lays the installed package out for it; paths are printed as in the repo.
echo "[lint] mypy motionscope.engine" >&2
view="$(mktemp -d)"
trap 'rm -rf "$view"' EXIT
mkdir "$view/motionscope"
for entry in motionscope/*; do ln -s "$ROOT/$entry" "$view/motionscope/"; done
for package in engine viewer shaders assets_procedural; do ln -s "$ROOT/$package" "$view/motionscope/$package"; done
cd "$view"
MYPYPATH="$view" "$BIN/mypy" --config-file "$ROOT/pyproject.toml" --cache-dir "$ROOT/.mypy_cache" \
  --python-executable "$BIN/python" -p motionscope.engine | sed -e "s#^motionscope/engine/#engine/#" || status=1
exit $status
