// What the OpenGL of this process is: the renderer, vendor and version strings of a context
// made for the purpose, and whether the renderer is a software rasterizer (Mesa's llvmpipe,
// softpipe or swrast and the like), where the GL backend runs on the CPU cores through an
// emulated GPU and the CPU backend is faster (docs/gl_backend.md). `mvr render --backend
// auto` chooses by it.
#pragma once

#include <string>

namespace mvr::gl {

struct GlInfo {
    bool ok = false;  // a context was made and answered
    std::string renderer, vendor, version;
    std::string error;  // why not, when !ok
};

// Makes a 1x1 off-screen VTK window, reads GL_RENDERER, GL_VENDOR and GL_VERSION and closes
// it; the answer is kept for the life of the process. Ask gl_context_available() first: VTK
// aborts the process without an X display.
const GlInfo& query_gl_info();

// True for renderer strings of software rasterizers (case-insensitive): llvmpipe, softpipe,
// swrast, "software rasterizer", lavapipe, SwiftShader, Microsoft's "Basic Render" and
// "GDI Generic", Apple's "Software Renderer". `which` gets the name that matched.
bool is_software_renderer(const std::string& renderer, std::string* which = nullptr);

// The backend `auto` takes on a machine whose OpenGL is `info`: "cpu" where the renderer is
// a software rasterizer or could not be asked, else "gl". `reason` says why, naming the
// renderer.
std::string auto_backend(const GlInfo& info, std::string* reason);

}  // namespace mvr::gl
