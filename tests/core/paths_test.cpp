// The fast paths change the work, never the picture: the vector path against the scalar
// path, empty-space skipping against none, and skipping that follows transfer-function edits.
#include <gtest/gtest.h>

#include "plugin/core/kernel.h"
#include "plugin/core/raycaster.h"
#include "ui/scene/scene.h"

using namespace mvr;

namespace {

Scene phantom_scene(int px) {
    SceneDesc d = default_scene();
    d.data.phantom.size = 64;
    d.render.width = d.render.height = px;
    return build_scene(d);
}

struct Restore {
    ~Restore() {
        kernel::set_simd_enabled(true);
        kernel::set_skipping_enabled(true);
    }
};

}  // namespace

TEST(Paths, VectorPathMatchesScalarPath) {
    Restore restore;
    Scene s = phantom_scene(64);
    for (OverlapMode m : {OverlapMode::Sequential, OverlapMode::Weighted, OverlapMode::Extinction}) {
        RenderSettings st = s.plan.settings;
        st.overlap = m;
        kernel::set_simd_enabled(true);
        RenderStats vs;
        Image v = render_cpu(s.plan.volumes, s.camera, st, &vs);
        kernel::set_simd_enabled(false);
        RenderStats ss;
        Image sc = render_cpu(s.plan.volumes, s.camera, st, &ss);
        EXPECT_EQ(ss.simd, "scalar");
        // Same samples and classification; the vector path composites by a scan (products
        // in another order) and uses Highway's log1p/expm1: 2e-4 (measured ~2e-5).
        ImageError e = image_error(v, sc);
        EXPECT_LE(e.max_abs, 2e-4) << overlap_name(m) << " " << e.str();
    }
}

TEST(Paths, PreintegratedVectorPathMatchesScalarPath) {
    // Pre-integrated volumes have their own vector classification (segment ends shared
    // between lanes, optical depth from the prefix integral, colour from the 2D table); the
    // scalar path computes the same segments one at a time, in double.
    Restore restore;
    Scene s = phantom_scene(64);
    for (OverlapMode m : {OverlapMode::Sequential, OverlapMode::Extinction}) {
        RenderSettings st = s.plan.settings;
        st.overlap = m;
        st.integrator = Integrator::Preintegrated;
        kernel::set_simd_enabled(true);
        RenderStats vs;
        Image v = render_cpu(s.plan.volumes, s.camera, st, &vs);
        EXPECT_NE(vs.simd, "scalar");
        kernel::set_simd_enabled(false);
        Image sc = render_cpu(s.plan.volumes, s.camera, st);
        // Float against double optical depths of nearly opaque segments: a few pixels differ
        // by up to ~2.5e-4 (measured), the image as a whole by ~5e-6 rms.
        ImageError e = image_error(v, sc);
        EXPECT_LE(e.max_abs, 5e-4) << overlap_name(m) << " " << e.str();
        EXPECT_LE(e.rmse, 2e-5) << overlap_name(m) << " " << e.str();
        // And pre-integration does change the picture (a little: the phantom's TFs are smooth).
        st.integrator = Integrator::Exponential;
        kernel::set_simd_enabled(true);
        Image ex = render_cpu(s.plan.volumes, s.camera, st);
        EXPECT_GT(image_error(v, ex).max_abs, 1e-4);
    }
}

TEST(Paths, SkippingDoesNotChangeThePictureAndSavesSamples) {
    Restore restore;
    Scene s = phantom_scene(64);
    kernel::set_skipping_enabled(false);
    RenderStats full;
    Image a = render_cpu(s.plan.volumes, s.camera, s.plan.settings, &full);
    kernel::set_skipping_enabled(true);
    RenderStats skip;
    Image b = render_cpu(s.plan.volumes, s.camera, s.plan.settings, &skip);
    ImageError e = image_error(a, b);
    // Skipped samples have no opacity. What remains is rounding: where another volume's part
    // of a stretch is empty, the smart selector composites directly instead of through the
    // sample array (measured max 8e-5): 2e-4.
    EXPECT_LE(e.max_abs, 2e-4) << e.str();
    EXPECT_LT(static_cast<double>(skip.samples), 0.8 * static_cast<double>(full.samples));
}

TEST(Paths, SkippingFollowsTransferFunctionEdits) {
    Restore restore;
    Scene s = phantom_scene(48);
    // Bone only where its TF is opaque: raise the threshold, then lower it again.
    std::vector<RenderVolume> vols;
    for (const auto& v : s.plan.volumes)
        if (v.name == "bone") vols.push_back(v);
    ASSERT_EQ(vols.size(), 1u);
    TransferFunction high = vols[0].tf, low = vols[0].tf;
    high.opacity = {{1100, 0}, {1200, 0.5}};
    low.opacity = {{-1000, 0.02}, {0, 0.02}};
    uint64_t samples[2];
    int i = 0;
    for (const TransferFunction* tf : {&high, &low}) {
        vols[0].tf = *tf;
        kernel::set_skipping_enabled(true);
        RenderStats st;
        Image with = render_cpu(vols, s.camera, s.plan.settings, &st);
        kernel::set_skipping_enabled(false);
        Image without = render_cpu(vols, s.camera, s.plan.settings);
        EXPECT_LE(image_error(with, without).max_abs, 2e-4);
        samples[i++] = st.samples;
    }
    // The high threshold leaves most bricks empty; the low one makes them all visible.
    EXPECT_LT(samples[0], samples[1]);
}
