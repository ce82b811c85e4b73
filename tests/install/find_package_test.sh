#!/usr/bin/env bash
# Installs the built tree into a temporary prefix, builds examples/find_package against it
# with find_package(mvr) (outside the tree, nothing of the tree on its include path) and runs
# the program on both backends: it checks its own pixels. Usage: find_package_test.sh BUILD SRC
set -euo pipefail
build=$1 src=$2
work=$(mktemp -d "${TMPDIR:-/tmp}/mvr_install.XXXXXX")
trap 'rm -rf "$work"' EXIT
cmake --install "$build" --prefix "$work/prefix" >"$work/install.log"
test -f "$work/prefix/lib/cmake/mvr/mvrConfig.cmake"
test -f "$work/prefix/include/mvr/plugin/vtk/vtkMvrSubspaceMapper.h"
cp -r "$src/examples/find_package" "$work/app"
cmake -S "$work/app" -B "$work/app/build" -DCMAKE_PREFIX_PATH="$work/prefix" \
      -DCMAKE_BUILD_TYPE=Release >"$work/configure.log" || { cat "$work/configure.log"; exit 1; }
cmake --build "$work/app/build" -j2 >"$work/build.log" 2>&1 || { cat "$work/build.log"; exit 1; }
# The app's includes come from the prefix, not from the source tree.
if grep -rq -- "$src/plugin" "$work/app/build/CMakeFiles" 2>/dev/null; then
  echo "the app was compiled against the source tree, not the installed headers"; exit 1
fi
"$work/app/build/mvr_app"
"$work/app/build/mvr_app" --gl
