// The GL backend's part of `mvr check`: each stability case rendered by the GLSL ray caster
// into a float target and compared with the same expectation as the CPU backend.
#include <vtkNew.h>
#include <vtkOpenGLRenderWindow.h>
#include <vtkRenderWindow.h>

#include <chrono>
#include <cmath>
#include <cstdio>

#include "plugin/vtk/gl/gl_renderer.h"
#include "ui/scene/stability.h"

namespace mvr {

// Fills `out` with one result per case; false (and `why`) when no GL context can be made.
bool check_cases_gl(const std::vector<StabilityCase>& cases, std::vector<CheckResult>& out,
                    std::string* why) {
    if (!gl::gl_context_available(why)) return false;
    vtkNew<vtkRenderWindow> win;
    win->SetOffScreenRendering(1);
    win->SetMultiSamples(0);
    win->SetSize(64, 64);
    win->Render();
    auto* gwin = vtkOpenGLRenderWindow::SafeDownCast(win);
    if (!gwin) {
        if (why) *why = "the render window is not an OpenGL window";
        return false;
    }
    gl::GlRenderer renderer;
    int cpu_only = 0;
    for (const auto& c : cases) {
        if (!gl::supports_integrator(c.settings.integrator)) {
            ++cpu_only;  // trapezoid and adaptive: the CPU rows stand for them
            continue;
        }
        CheckResult r;
        r.name = c.name;
        r.backend = "gl";
        r.expectation = c.expectation;
        r.tolerance = c.tolerance;
        Image im;
        try {
            im = renderer.render_image(gwin, c.volumes, c.camera, c.settings, &r.seconds);
        } catch (const std::exception& e) {
            r.note = e.what();
            out.push_back(r);
            continue;
        }
        score(im, expected_image(c), c, r);
        if (c.check_order_independence) {
            // As check_case_cpu: the volumes in reverse order must give the same picture.
            std::vector<RenderVolume> rev(c.volumes.rbegin(), c.volumes.rend());
            try {
                double d = image_error(renderer.render_image(gwin, rev, c.camera, c.settings), im).max_abs;
                if (d > 1e-5) {
                    r.passed = false;
                    char buf[96];
                    std::snprintf(buf, sizeof buf, "order dependent: %.2g", d);
                    r.note = buf;
                }
            } catch (const std::exception& e) {
                r.passed = false;
                r.note = e.what();
            }
        }
        out.push_back(r);
    }
    renderer.release(win);
    if (cpu_only > 0)
        std::fprintf(stderr, "mvr check: %d case(s) of CPU-only integrators (trapezoid, adaptive) not run on GL\n",
                     cpu_only);
    return true;
}

}  // namespace mvr
