#include "plugin/vtk/gl/gl_info.h"

#include <vtk_glew.h>  // before any other GL header
#include <vtkNew.h>
#include <vtkOpenGLRenderWindow.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>

#include <algorithm>
#include <cctype>
#include <mutex>

namespace mvr::gl {

namespace {

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
    return s;
}

std::string gl_string(GLenum name) {
    const auto* s = reinterpret_cast<const char*>(glGetString(name));
    return s ? s : "";
}

}  // namespace

bool is_software_renderer(const std::string& renderer, std::string* which) {
    static const char* const kSoftware[] = {"llvmpipe",         "softpipe",    "swrast",
                                            "software rasterizer", "lavapipe", "swiftshader",
                                            "basic render",     "gdi generic", "software renderer"};
    const std::string r = lower(renderer);
    for (const char* s : kSoftware)
        if (r.find(s) != std::string::npos) {
            if (which) *which = s;
            return true;
        }
    return false;
}

std::string auto_backend(const GlInfo& info, std::string* reason) {
    std::string why, which;
    std::string backend = "gl";
    if (!info.ok) {
        backend = "cpu";
        why = "could not ask the OpenGL renderer what it is (" + info.error + ")";
    } else if (is_software_renderer(info.renderer, &which)) {
        backend = "cpu";
        why = "the OpenGL renderer \"" + info.renderer + "\" is a software rasterizer (" + which +
              "): GL would run on the CPU cores through an emulated GPU, the CPU backend is faster";
    } else {
        why = "the OpenGL renderer \"" + info.renderer + "\" (" + info.vendor +
              ") is a GPU, not a software rasterizer";
    }
    if (reason) *reason = why;
    return backend;
}

const GlInfo& query_gl_info() {
    static std::once_flag once;
    static GlInfo info;
    std::call_once(once, [] {
        vtkNew<vtkRenderWindow> win;
        win->SetOffScreenRendering(1);
        win->SetMultiSamples(0);
        win->SetSize(1, 1);
        vtkNew<vtkRenderer> ren;
        win->AddRenderer(ren);
        win->Render();  // makes and initialises the context
        auto* gl = vtkOpenGLRenderWindow::SafeDownCast(win);
        if (!gl) {
            info.error = "the render window is not an OpenGL window";
            return;
        }
        gl->MakeCurrent();
        info.renderer = gl_string(GL_RENDERER);
        info.vendor = gl_string(GL_VENDOR);
        info.version = gl_string(GL_VERSION);
        info.ok = !info.renderer.empty();
        if (!info.ok) info.error = "the OpenGL context gave no renderer string";
        win->Finalize();
    });
    return info;
}

}  // namespace mvr::gl
