#!/usr/bin/env bash
# Real X input for tests/viewer/viewer_run_test.cpp (XTEST events through xdotool, as a user's
# mouse and keyboard): start `mvr view` (default 1100x760 layout), drag to rotate over the
# view, click into the TF canvas and drag the new point, F2 (hide bone), h (hide the panels),
# q (quit: the viewer writes its last frame and the edited scene).
# usage: xvfb-run -a bash xdotool_session.sh OUT_DIR MVR   (a display of its own)
set -u
# Between actions the viewer must have drawn at least one frame, or a release and the next
# press fall into one frame and read as one long drag: a full-quality 1100x760 frame takes
# 0.5-1.5 s on two busy cores, so each action waits PAUSE seconds.
PAUSE=${MVR_XDOTOOL_PAUSE:-2.5}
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
sleep "$PAUSE"  # the first full-quality frame
xdotool mousemove --window "$wid" 450 200
sleep "$PAUSE"
xdotool mousedown 1
for x in 470 490 510 530; do xdotool mousemove --window "$wid" "$x" 205; sleep 0.15; done
xdotool mouseup 1
sleep "$PAUSE"
xdotool mousemove --window "$wid" 700 560
sleep "$PAUSE"
xdotool mousedown 1
sleep 0.3
for y in 540 520 500; do xdotool mousemove --window "$wid" 705 "$y"; sleep 0.15; done
xdotool mouseup 1
sleep "$PAUSE"
xdotool mousemove --window "$wid" 1090 20
sleep "$PAUSE"
xdotool key F2
sleep "$PAUSE"
xdotool key h
sleep "$PAUSE"
xdotool key q
wait "$pid"
