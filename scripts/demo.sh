#!/usr/bin/env bash
# Set up (see setup.sh) and run the main job: the viewer on a built-in procedural motion,
# or, with no display, a headless render of it to PNG and MP4 (paths printed on stdout).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$ROOT/scripts/setup.sh"
exec "$ROOT/.venv/bin/motionscope" demo "$@"
