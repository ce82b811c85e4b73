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
    for (const auto& c : cases) {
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
        r.non_finite = count_non_finite(im);
        r.out_of_range = count_outside(im, 0, 1);
        Image expected;
        if (c.closed_form) {
            expected = c.closed_form();
        } else {
            ReferenceSettings rs;
            rs.refine = 8;
            expected = render_reference(c.volumes, c.camera, c.settings, rs);
        }
        double sum = 0;
        size_t n = 0;
        for (size_t i = 0; i < im.rgba.size() && i < expected.rgba.size(); ++i) {
            float e = expected.rgba[i];
            if (std::isnan(e)) continue;
            double d = std::fabs(static_cast<double>(im.rgba[i]) - e);
            if (!std::isfinite(d)) continue;
            r.max_error = std::max(r.max_error, d);
            sum += d * d;
            ++n;
        }
        r.rmse = n ? std::sqrt(sum / n) : 0;
        r.passed = r.non_finite == 0 && r.out_of_range == 0 && r.max_error <= c.tolerance;
        out.push_back(r);
    }
    renderer.release(win);
    return true;
}

}  // namespace mvr
