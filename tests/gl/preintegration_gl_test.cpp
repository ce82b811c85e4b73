// Pre-integrated transfer functions on the GL backend (transfer_functions/preintegration.h):
// a step in the transfer function, crossed by coarse steps, is integrated up to the table's
// resolution instead of to the step; the program gets the lookup only where a volume needs
// it; the tables are rebuilt only when a TF or the step changes.
#include <gtest/gtest.h>

#include <cmath>

#include "plugin/core/raycaster.h"
#include "tests/gl/gl_testing.h"
#include "ui/scene/stability.h"

using namespace mvr;
using namespace mvr::gltest;

namespace {

StabilityCase find_case(const std::string& name) {
    for (auto& c : stability_suite(true))
        if (c.name == name) return c;
    ADD_FAILURE() << "no stability case " << name;
    return {};
}

// Overlapping step-TF volumes: the step_tf grid (a ramp 0..1 along z over 40 mm) with steps
// at s = 0.3, 0.5, 0.7 and opacities 0.03, 0.05, 0.02 per mm, all white (so the extinction
// mixture of the overlap is white too): T = exp(-sum sigma_v L_v), L_v = 40 (1 - s_v).
StabilityCase overlapping_steps() {
    StabilityCase c = find_case("step_tf");
    c.name = "overlapping_steps";
    const double steps[3] = {0.3, 0.5, 0.7}, alphas[3] = {0.03, 0.05, 0.02};
    RenderVolume base = c.volumes[0];
    c.volumes.clear();
    double tau = 0;
    for (int i = 0; i < 3; ++i) {
        RenderVolume v = base;
        v.name = "step" + std::to_string(i);
        v.tf.opacity = {{0, 0}, {steps[i], 0}, {steps[i], alphas[i]}, {1, alphas[i]}};
        c.volumes.push_back(v);
        tau += -std::log(1 - alphas[i]) * 40.0 * (1 - steps[i]);
    }
    c.settings.overlap = OverlapMode::Extinction;
    const double T = std::exp(-tau);
    const int px = c.settings.width;
    c.closed_form = [=]() {
        Image im(px, px);
        for (size_t p = 0; p < im.pixel_count(); ++p)
            for (int q = 0; q < 4; ++q) im.rgba[p * 4 + q] = static_cast<float>(1 - T);
        return im;
    };
    c.expectation = "closed form: T = exp(-sum sigma_v L_v)";
    return c;
}

double error_against(const Image& im, const Image& expected) {
    return image_error(im, expected).max_abs;
}

}  // namespace

// The stability suite's step_tf case and three overlapping step TFs at coarse steps: with
// pre-integration the error against the closed form is at least 10x lower than with one
// sample per step (whose error is first order in the step).
TEST_F(GlTest, PreintegrationCutsTheStepTfErrorTenfold) {
    for (const StabilityCase& base : {find_case("step_tf"), overlapping_steps()}) {
        const Image expected = expected_image(base);
        for (double ds : {1.3, 2.7}) {
            StabilityCase c = base;
            c.settings.sample_distance = ds;
            gl::GlRenderer r;
            Image plain = r.render_image(context(), c.volumes, c.camera, c.settings);
            EXPECT_FALSE(r.plan().preintegration());
            EXPECT_EQ(r.source().find("mvrPreTables"), std::string::npos)
                << "no pre-integration code where no volume is pre-integrated";
            c.settings.integrator = Integrator::Preintegrated;
            Image pre = r.render_image(context(), c.volumes, c.camera, c.settings);
            EXPECT_TRUE(r.plan().preintegration());
            EXPECT_EQ(count_non_finite(pre), 0u);
            EXPECT_EQ(count_outside(pre, 0.0f, 1.0f), 0u);
            const double e_plain = error_against(plain, expected);
            const double e_pre = error_against(pre, expected);
            std::printf("[ measured ] %-18s ds %.1f: max error exponential %.3g, pre-integrated %.3g "
                        "(%.0fx)\n",
                        c.name.c_str(), ds, e_plain, e_pre, e_plain / e_pre);
            EXPECT_GT(e_plain, 2e-4) << "the step is not resolved by one sample per step";
            EXPECT_LE(10 * e_pre, e_plain) << c.name << " ds " << ds;
            r.release(window);
        }
    }
}

// Only pre-integrated volumes get the lookup; a TF edit rebuilds only the table of that TF.
TEST_F(GlTest, PreintegrationOnlyWhereAVolumeNeedsIt) {
    StabilityCase c = overlapping_steps();
    c.settings.sample_distance = 1.3;
    c.volumes[1].preintegrated = true;
    gl::GlRenderer r;
    Image im = r.render_image(context(), c.volumes, c.camera, c.settings);
    EXPECT_GT(coverage(im), 0.5);
    EXPECT_TRUE(r.plan().volumes[1].preintegrated);
    EXPECT_FALSE(r.plan().volumes[0].preintegrated);
    EXPECT_EQ(r.counters().preintegration_builds, 1);
    const std::string& src = r.source();
    EXPECT_NE(src.find("uniform vec4 mvrPreTable1;"), std::string::npos);
    EXPECT_EQ(src.find("uniform vec4 mvrPreTable0;"), std::string::npos);
    EXPECT_EQ(src.find("uniform vec4 mvrPreTable2;"), std::string::npos);
    // The camera moves: nothing rebuilt. The step changes: the table is rebuilt.
    Camera cam = c.camera;
    cam.position.x += 0.5;
    r.render_image(context(), c.volumes, cam, c.settings);
    EXPECT_EQ(r.counters().preintegration_builds, 1);
    c.settings.sample_distance = 1.1;
    r.render_image(context(), c.volumes, cam, c.settings);
    EXPECT_EQ(r.counters().preintegration_builds, 2);
    EXPECT_EQ(r.counters().compiles, 1) << "a new step is a uniform, not a program";
    r.release(window);
}
