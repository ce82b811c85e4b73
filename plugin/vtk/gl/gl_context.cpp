// Asking X before VTK does: Debian's VTK is built for X only and aborts the whole process
// ("bad X server connection") when it cannot open the display, so `auto` must find out
// first. Kept apart from the renderer: Xlib's macros (None, Bool, Status) clash with VTK.
#include <X11/Xlib.h>

#include <chrono>
#include <cstdlib>
#include <mutex>
#include <string>
#include <thread>

namespace mvr::gl {

namespace {

// The connection of the first successful check, kept for the life of the process. An X
// server started without -noreset (Xvfb under xvfb-run) resets when its last client leaves
// and refuses connections while it does: if this check closed its connection, VTK's own
// connection right after could meet that reset, and VTK aborts on a failed connection.
Display* g_display = nullptr;
std::string g_display_name;
std::mutex g_mutex;

}  // namespace

bool gl_context_available(std::string* why) {
    std::lock_guard<std::mutex> lock(g_mutex);
    const char* display = std::getenv("DISPLAY");
    if (!display || !*display) {
        if (why)
            *why =
                "no X display (DISPLAY is not set); OpenGL needs X here: run under "
                "xvfb-run -a -s \"-screen 0 1280x1024x24\"";
        return false;
    }
    if (g_display && g_display_name == display) {
        if (why) why->clear();
        return true;
    }
    // A server that is resetting (its previous last client just left) refuses connections
    // for a moment: try for up to two seconds before saying there is none.
    Display* dpy = nullptr;
    for (int attempt = 0; attempt < 20 && !dpy; ++attempt) {
        dpy = XOpenDisplay(display);
        if (!dpy) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    if (!dpy) {
        if (why) *why = std::string("cannot open X display \"") + display + "\"";
        return false;
    }
    int opcode = 0, event = 0, error = 0;
    if (!XQueryExtension(dpy, "GLX", &opcode, &event, &error)) {
        XCloseDisplay(dpy);
        if (why) *why = std::string("X display \"") + display + "\" has no GLX extension";
        return false;
    }
    if (g_display) XCloseDisplay(g_display);
    g_display = dpy;
    g_display_name = display;
    if (why) why->clear();
    return true;
}

}  // namespace mvr::gl
