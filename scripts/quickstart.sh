#!/usr/bin/env bash
# Installs what is missing, builds, and renders the embedded default scene (the pelvis
# phantom: muscle, bone and organ volumes) to out/default.png.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
bash scripts/build.sh
mkdir -p out
./build/mvr render default -o out/default.png --stats
