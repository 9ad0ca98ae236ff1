#!/usr/bin/env bash
# One idempotent set-up for a fresh machine, used by scripts/demo.sh and scripts/test.sh:
#   1. Debian packages the headless GL path and the real-window tests need;
#   2. a virtual environment in .venv;
#   3. PyTorch (the CPU wheel on this disk when there is one, not the multi-GB CUDA build);
#   4. motionscope itself, editable, with its test extras.
# Logs go to stderr; a second run with nothing to do takes about a second.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
say() { echo "[setup] $*" >&2; }

# --- 1. Debian packages ------------------------------------------------------------------
# libegl1 libegl-mesa0 libgl1-mesa-dri: headless OpenGL through EGL (Mesa llvmpipe, no GPU needed)
# xvfb: a virtual display for the real-window smoke test
# chromium chromium-driver: the web rating page's end-to-end test (Playwright drives /usr/bin/chromium)
# glslang-tools: glslangValidator checks the shaders' GLSL ES 3.00 translation for WebGL2
APT_PACKAGES=(libegl1 libegl-mesa0 libgl1-mesa-dri xvfb xauth chromium chromium-driver glslang-tools)
if [ -n "${MOTIONSCOPE_EXTRA_APT:-}" ]; then read -r -a extra <<<"$MOTIONSCOPE_EXTRA_APT"; APT_PACKAGES+=("${extra[@]}"); fi
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null; then
    say "installing Debian packages: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >&2
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
  else
    say "missing Debian packages: ${missing[*]}"
    say "install them with:  sudo apt-get install -y ${missing[*]}"
    exit 1
  fi
fi

# --- 2. virtual environment ----------------------------------------------------------------
PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  say "creating .venv with $($PY --version)"
  "$PY" -m venv .venv
fi
VPY="$ROOT/.venv/bin/python"
pip_install() { "$VPY" -m pip install --disable-pip-version-check -q "$@" 2>&1 | grep -v "^WARNING: Location" >&2 || true; }

# --- 3. PyTorch ----------------------------------------------------------------------------
if ! "$VPY" -c "import torch" 2>/dev/null; then
  pyver=$("$VPY" -c 'import sys; print(f"cp{sys.version_info[0]}{sys.version_info[1]}")')
  wheel=$(ls /opt/wheels/torch-*+cpu-"$pyver"-*.whl 2>/dev/null | sort -V | tail -n 1 || true)
  if [ -n "$wheel" ]; then
    say "installing the CPU build of PyTorch found on disk: $wheel"
    pip_install "$wheel"
  else
    say "no CPU PyTorch wheel on disk; installing torch from the package index (may be large)"
    pip_install torch
  fi
  "$VPY" -c "import torch" 2>/dev/null || { say "PyTorch failed to install"; exit 1; }
fi

# --- 4. motionscope ------------------------------------------------------------------------
stamp=.venv/.motionscope-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  say "installing motionscope (editable) and its test dependencies"
  pip_install -e ".[test]"
  "$VPY" -c "import motionscope" || { say "motionscope failed to install"; exit 1; }
  touch "$stamp"
fi
