#!/usr/bin/env bash
# Real X input for tests/viewer/viewer_run_test.cpp (XTEST events through xdotool, as a user's
# mouse and keyboard): start `mvr view` (default 1100x760 layout), drag to rotate over the
# view, click into the TF canvas and drag the new point, F2 (hide bone), h (hide the panels),
# q (quit: the viewer writes its last frame and the edited scene).
# usage: xvfb-run -a bash xdotool_session.sh OUT_DIR MVR   (a display of its own)
set -u
D=$1
MVR=$2
"$MVR" view --screenshot "$D/x.png" --save-on-exit "$D/saved.json" >"$D/out" 2>"$D/err" &
pid=$!
wid=""
for _ in $(seq 100); do
  wid=$(xdotool search --pid "$pid" --name '^mvr view$' 2>/dev/null | head -1)
  [ -n "$wid" ] && break
  sleep 0.1
done
if [ -z "$wid" ]; then
  echo "xdotool_session: no window called 'mvr view'" >&2
  kill "$pid"
  exit 1
fi
sleep 2  # the first full-quality frame
xdotool mousemove --window "$wid" 450 200 mousedown 1
for x in 470 490 510 530; do xdotool mousemove --window "$wid" "$x" 205; sleep 0.15; done
xdotool mouseup 1
sleep 1
xdotool mousemove --window "$wid" 700 560 mousedown 1
sleep 0.3
for y in 540 520 500; do xdotool mousemove --window "$wid" 705 "$y"; sleep 0.15; done
xdotool mouseup 1
sleep 1
xdotool mousemove --window "$wid" 1090 20
sleep 0.3
xdotool key F2
sleep 1
xdotool key h
sleep 1
xdotool key q
wait "$pid"
