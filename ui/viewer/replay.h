// Recorded input for `mvr view --replay FILE` and `--record FILE`: one event per line,
// "FRAME KIND ARGS", FRAME the frame the event is applied at (0 is the first):
//   FRAME mouse X Y BUTTONS [shift|ctrl]  pointer at (X, Y) window pixels, BUTTONS a bit
//                                mask (1 left, 2 right, 4 middle), the modifier held with
//                                it; all held until the next mouse line
//   FRAME wheel DY               one scroll of DY notches
//   FRAME key NAME [shift|ctrl]  a key press, NAME a GLFW key as text ("a", "1", "f2", "z")
//   FRAME do COMMAND ARGS...     a panel action, as the widget does it (see viewer.cpp):
//                                toggle TISSUE | opacity TISSUE S | tf-add TISSUE X A |
//                                tf-wl TISSUE SHIFT SCALE | tf-undo TISSUE | tf-redo TISSUE |
//                                tf-load TISSUE PATH | open PATH | view NAME | explode E |
//                                screenshot PATH | save PATH [overwrite] | estimate-error | step MM |
//                                undo | redo
// '#' starts a comment. No VTK, no ImGui, no GLFW.
#pragma once

#include <string>
#include <vector>

namespace mvr::viewer {

struct ReplayEvent {
    int frame = 0;
    int line = 0;
    std::string kind;     // mouse wheel key do
    double x = 0, y = 0;  // mouse position, or wheel dy in x
    int buttons = 0;
    std::vector<std::string> args;  // key: name [mods]; do: command and arguments
};

// Throws mvr::Error "file:line: ..." on a malformed line; events sorted by frame (stable).
std::vector<ReplayEvent> parse_replay(const std::string& text, const std::string& file);
std::vector<ReplayEvent> load_replay(const std::string& path);
std::string format_event(const ReplayEvent& e);

}  // namespace mvr::viewer
