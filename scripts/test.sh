#!/usr/bin/env bash
# Installs what is missing, builds mvr and runs every test (ctest) under a virtual X server:
# Debian's VTK renders through X only, and the mapper tests look at the pixels VTK draws.
# This is the README's test command and exactly what .ci/run runs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
bash scripts/build.sh
# xvfb-run breaks when TMPDIR holds a space (it splits the path of its auth file, then no
# client can open the display): give it one in /tmp.
xauth_file=$(mktemp -p /tmp mvr-xauth.XXXXXX)
trap 'rm -f "$xauth_file"' EXIT
cd build
xvfb-run -a -f "$xauth_file" -s "-screen 0 1280x1024x24" ctest --output-on-failure "$@"
