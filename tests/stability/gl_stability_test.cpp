// The stability suite (ui/scene/stability.h) on the GL backend: every case rendered by the
// GLSL ray caster into a float target and scored against the same expectation and tolerance
// as the CPU backend (what `mvr check --gl` prints): the full suite (MVR_GL_STABILITY_QUICK=1
// runs the quick one).
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>

#include "plugin/vtk/gl/gl_renderer.h"
#include "tests/gl/gl_testing.h"
#include "ui/scene/stability.h"

using namespace mvr;

namespace {

// The cases of the integrators the GL backend has (trapezoid and adaptive are CPU only).
std::vector<StabilityCase> suite() {
    std::vector<StabilityCase> out;
    for (auto& c : stability_suite(std::getenv("MVR_GL_STABILITY_QUICK") != nullptr))
        if (gl::supports_integrator(c.settings.integrator)) out.push_back(std::move(c));
    return out;
}

std::vector<std::string> case_names() {
    std::vector<std::string> out;
    for (const auto& c : suite()) out.push_back(c.name);
    return out;
}

class GlStability : public gltest::GlTest, public ::testing::WithParamInterface<std::string> {};

}  // namespace

TEST_P(GlStability, CasePassesOnGl) {
    StabilityCase c;
    for (auto& s : suite())
        if (s.name == GetParam()) c = std::move(s);
    ASSERT_EQ(c.name, GetParam());
    gl::GlRenderer r;
    CheckResult res;
    res.tolerance = c.tolerance;
    auto t0 = std::chrono::steady_clock::now();
    Image im = r.render_image(context(), c.volumes, c.camera, c.settings);
    double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    Image ex = expected_image(c);
    score(im, ex, c, res);
    if (std::getenv("MVR_GL_STABILITY_DEBUG"))
        for (size_t p = 0; p < std::min<size_t>(im.pixel_count(), 4); ++p)
            std::printf("pixel %zu: gl %.9g %.9g %.9g %.9g, expected %.9g %.9g %.9g %.9g\n", p,
                        im.rgba[p * 4], im.rgba[p * 4 + 1], im.rgba[p * 4 + 2], im.rgba[p * 4 + 3],
                        ex.rgba[p * 4], ex.rgba[p * 4 + 1], ex.rgba[p * 4 + 2], ex.rgba[p * 4 + 3]);
    EXPECT_TRUE(res.passed) << c.name << ": max error " << res.max_error << " (tolerance "
                            << c.tolerance << "), " << res.non_finite << " non-finite, "
                            << res.out_of_range << " out of [0, 1]";
    EXPECT_LT(secs, 20.0) << "program build and draw of " << c.name << " on this GL";
    if (c.check_order_independence) {
        std::vector<RenderVolume> rev(c.volumes.rbegin(), c.volumes.rend());
        double d = image_error(r.render_image(context(), rev, c.camera, c.settings), im).max_abs;
        EXPECT_LE(d, 1e-5) << "order dependent";
    }
    r.release(window);
}

INSTANTIATE_TEST_SUITE_P(Suite, GlStability, ::testing::ValuesIn(case_names()),
                         [](const ::testing::TestParamInfo<std::string>& i) {
                             std::string n = i.param;
                             for (char& ch : n)
                                 if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
                             return n;
                         });
