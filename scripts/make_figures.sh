#!/usr/bin/env bash
# Regenerates the pictures in docs/images/ (shown in the README) from the sample configs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
mkdir -p docs/images
for s in default exploded overlapped two_cubes three_cubes two_cubes_overlap real_mr_kmeans; do
  ./build/mvr render "sample_configs/$s.json" -o "docs/images/$s.png" --stats
done
# The one-command path on a TotalSegmentator-style folder (the phantom's masks).
ts=$(mktemp -d)
./build/mvr phantom -o "$ts/ct.nii.gz" --masks >/dev/null
./build/mvr render --ct "$ts/ct.nii.gz" --labels "$ts/ct_segmentations" -o docs/images/totalseg_folder.png --stats
rm -rf "$ts"
# The viewer with its TF editor open (needs an X display: under xvfb-run when there is none).
run_x() { if [ -n "${DISPLAY:-}" ]; then "$@"; else xvfb-run -a -s "-screen 0 1280x1024x24" "$@"; fi; }
run_x ./build/mvr view --replay docs/viewer_figure.replay --frames 12 --screenshot docs/images/viewer.png --force
