// Built-in presets: they validate, and they are Slicer's numbers.
#include "transfer_functions/presets.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <string>

#include "plugin/base/error.h"
#include "tests/test_util.h"
#include "transfer_functions/tf_io.h"

namespace mvr {
namespace {

template <typename F>
std::string error_of(F f) {
    try {
        f();
    } catch (const Error& e) {
        return e.what();
    }
    return "<no error>";
}

TEST(TfPresets, EveryPresetValidates) {
    auto names = preset_names();
    EXPECT_GE(names.size(), 20u);
    for (const auto& n : names) {
        TransferFunction tf = preset(n);
        EXPECT_EQ(tf.name, n);
        EXPECT_EQ(error_of([&] { tf.validate(n); }), "<no error>");
        EXPECT_FALSE(tf.color.empty()) << n;
        EXPECT_EQ(tf.unit_distance, 1.0);
        EXPECT_NE(preset_source(n).find("presets.xml"), std::string::npos);
    }
}

TEST(TfPresets, TheOnesMvrNeedsExist) {
    auto names = preset_names();
    for (const char* n :
         {"ct-bone", "ct-muscle", "ct-soft-tissue", "ct-fat", "ct-lung", "ct-aaa", "ct-cardiac"})
        EXPECT_NE(std::find(names.begin(), names.end(), n), names.end()) << n;
}

TEST(TfPresets, NamesAreCaseInsensitiveAndUnknownNamesListTheKnownOnes) {
    EXPECT_EQ(preset("CT-Bone").opacity.size(), preset("ct-bone").opacity.size());
    EXPECT_EQ(preset_source("CT-Bone"), "3D Slicer presets.xml, VolumeProperty \"CT-Bone\"");
    std::string e = error_of([] { preset("ct-air"); });
    EXPECT_EQ(e.substr(0, 66),
              "unknown transfer-function preset \"ct-air\" (known presets: ct-aaa, ");
    EXPECT_NE(e.find("ct-bone"), std::string::npos);
    EXPECT_NE(e.find("ct-soft-tissue"), std::string::npos);
}

TEST(TfPresets, CtBoneShowsBoneNotAir) {
    TransferFunction b = preset("ct-bone");
    EXPECT_EQ(b.opacity_at(-1000), 0.0);  // air
    EXPECT_EQ(b.opacity_at(-20), 0.0);    // fat and water are below the ramp's start
    EXPECT_LT(b.opacity_at(0), 0.02);
    EXPECT_LT(b.opacity_at(100), 0.15);  // soft tissue: faint
    EXPECT_GT(b.opacity_at(700), 0.7);   // cortical bone: opaque-ish
    EXPECT_GT(b.opacity_at(1000), 0.7);
    EXPECT_GT(b.opacity_at(3000), 0.7);
}

TEST(TfPresets, NumbersMatchSlicersPresetsXml) {
    // CT-Bone: scalarOpacity="8 -3024 0 -16.4458 0 641.385 0.715686 3071 0.705882"
    TransferFunction b = preset("ct-bone");
    ASSERT_EQ(b.opacity.size(), 4u);
    EXPECT_EQ(b.opacity[1].x, -16.4458);
    EXPECT_EQ(b.opacity[2].x, 641.385);
    EXPECT_EQ(b.opacity[2].a, 0.715686);
    EXPECT_EQ(b.opacity[3].a, 0.705882);
    // colorTransfer="16 -3024 0 0 0 -16.4458 0.729412 0.254902 0.301961 641.385 0.905882
    // 0.815686 0.552941 3071 1 1 1"
    ASSERT_EQ(b.color.size(), 4u);
    EXPECT_EQ(b.color[1].r, 0.729412);
    EXPECT_EQ(b.color[1].g, 0.254902);
    EXPECT_EQ(b.color[1].b, 0.301961);
    EXPECT_EQ(b.color[2].b, 0.552941);

    // CT-Muscle: scalarOpacity="10 -3024 0 -155.407 0 217.641 0.676471 419.736 0.833333
    // 3071 0.803922"
    TransferFunction m = preset("ct-muscle");
    ASSERT_EQ(m.opacity.size(), 5u);
    EXPECT_EQ(m.opacity[1].x, -155.407);
    EXPECT_EQ(m.opacity[2].x, 217.641);
    EXPECT_EQ(m.opacity[2].a, 0.676471);
    EXPECT_EQ(m.opacity[3].a, 0.833333);
    // colorTransfer: "... 217.641 0.882353 0.603922 0.290196 ..."
    ASSERT_EQ(m.color.size(), 5u);
    EXPECT_EQ(m.color[2].x, 217.641);
    EXPECT_EQ(m.color[2].r, 0.882353);
    EXPECT_EQ(m.color[2].g, 0.603922);
    EXPECT_EQ(m.color[2].b, 0.290196);

    // CT-Soft-Tissue: scalarOpacity="10 -2048 0 -167.01 0 -160 1 240 1 3661 1"
    TransferFunction s = preset("ct-soft-tissue");
    ASSERT_EQ(s.opacity.size(), 5u);
    EXPECT_EQ(s.opacity[0].x, -2048.0);
    EXPECT_EQ(s.opacity[1].x, -167.01);
    EXPECT_EQ(s.opacity[2].x, -160.0);
    EXPECT_EQ(s.opacity[2].a, 1.0);
    EXPECT_EQ(s.opacity[4].x, 3661.0);
    // colorTransfer: "... -160 0.0556356 0.0556356 0.0556356 240 1 1 1 ..."
    EXPECT_EQ(s.color[2].r, 0.0556356);
    EXPECT_EQ(s.color[3].x, 240.0);

    // CT-Fat: opacity 0.15 between -99 and -60 HU, nothing elsewhere.
    TransferFunction f = preset("ct-fat");
    EXPECT_DOUBLE_EQ(f.opacity_at(-80), 0.15);
    EXPECT_EQ(f.opacity_at(0), 0.0);
    EXPECT_EQ(f.opacity_at(-500), 0.0);
    ASSERT_EQ(f.color.size(), 9u);
    EXPECT_EQ(f.color[4].x, -65.481);
}

TEST(TfPresets, SlicerLightingAndGradientOpacityAreKept) {
    VolumePropertyExtras b = preset_volume_property("ct-bone");
    EXPECT_TRUE(b.shade);
    EXPECT_EQ(b.ambient, 0.1);
    EXPECT_EQ(b.diffuse, 0.9);
    EXPECT_EQ(b.specular, 0.2);
    EXPECT_EQ(b.specular_power, 10.0);
    ASSERT_EQ(b.gradient_opacity.size(), 2u);
    EXPECT_EQ(b.gradient_opacity[1].x, 255.0);
    EXPECT_FALSE(b.gradient_opacity_matters());
    VolumePropertyExtras s = preset_volume_property("ct-soft-tissue");
    EXPECT_FALSE(s.shade);
    EXPECT_EQ(s.ambient, 0.2);
    EXPECT_EQ(s.diffuse, 1.0);
    EXPECT_EQ(s.specular, 0.0);
    EXPECT_EQ(s.specular_power, 1.0);
    // CT-Fat: gradientOpacity="6 0 1 985.12 1 988 1"
    VolumePropertyExtras f = preset_volume_property("ct-fat");
    ASSERT_EQ(f.gradient_opacity.size(), 3u);
    EXPECT_EQ(f.gradient_opacity[2].x, 988.0);
}

TEST(TfPresets, EveryPresetRoundTripsThroughMvrJson) {
    std::string dir = testing::temp_dir("tf_presets");
    for (const auto& n : preset_names()) {
        TransferFunction tf = preset(n);
        std::string path = dir + "/" + n + ".json";
        save_transfer_function(tf, path);
        TransferFunction back = load_transfer_function(path);
        ASSERT_EQ(back.opacity.size(), tf.opacity.size()) << n;
        for (size_t i = 0; i < tf.opacity.size(); ++i) {
            EXPECT_EQ(back.opacity[i].x, tf.opacity[i].x) << n;
            EXPECT_EQ(back.opacity[i].a, tf.opacity[i].a) << n;
        }
        ASSERT_EQ(back.color.size(), tf.color.size()) << n;
        for (size_t i = 0; i < tf.color.size(); ++i) {
            EXPECT_EQ(back.color[i].x, tf.color[i].x) << n;
            EXPECT_EQ(back.color[i].r, tf.color[i].r) << n;
            EXPECT_EQ(back.color[i].g, tf.color[i].g) << n;
            EXPECT_EQ(back.color[i].b, tf.color[i].b) << n;
        }
    }
}

}  // namespace
}  // namespace mvr
