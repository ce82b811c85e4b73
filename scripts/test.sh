#!/usr/bin/env bash
# Builds mvr and runs every test (ctest) under a virtual X server: Debian's VTK renders
# through X only, and the mapper tests look at the pixels VTK draws.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
cd build
xvfb-run -a -s "-screen 0 1280x1024x24" ctest --output-on-failure "$@"
