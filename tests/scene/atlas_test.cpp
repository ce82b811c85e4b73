// Many volumes: an atlas-like scene with one volume per label and parcel (100+ volumes).
#include <gtest/gtest.h>

#include "tests/test_util.h"
#include "ui/scene/scene.h"

using namespace mvr;
namespace tu = mvr::testing;

namespace {

Scene atlas(int parcels) {
    std::string dir = tu::temp_dir("atlas");
    tu::write_text(dir + "/a.json", R"({"data": {"ct": "phantom", "phantom": {"size": 64}, "atlas": {"parcels": )" +
                                        std::to_string(parcels) + R"(}}, "render": {"size": [80, 80]}})");
    return build_scene(parse_scene(dir + "/a.json"));
}

}  // namespace

TEST(Atlas, OneVolumePerLabelAndParcelAndTheyRender) {
    Scene one = atlas(1), four = atlas(4);
    // The phantom's muscle, bone and organ labels: 23 of them.
    EXPECT_EQ(one.plan.volumes.size(), 23u);
    EXPECT_GE(four.plan.volumes.size(), 80u);
    EXPECT_LE(four.plan.volumes.size(), 92u);
    RenderStats s1, s4;
    Image a = render_scene(one, &s1), b = render_scene(four, &s4);
    EXPECT_EQ(count_non_finite(b), 0u);
    // Parcels partition each label's mask, and their interpolated masks add up across a cut,
    // so the picture barely changes (stated: RMSE < 0.01).
    ImageError e = image_error(a, b);
    EXPECT_LT(e.rmse, 0.01) << e.str();
    double lit = 0;
    for (size_t p = 0; p < b.pixel_count(); ++p) lit += b.rgba[p * 4 + 3];
    EXPECT_GT(lit / b.pixel_count(), 0.05);
    // Cost follows the samples taken, not volumes times the union box: 4x the volumes take
    // about the same samples (the parcel boxes are smaller and overlap only at their cuts).
    EXPECT_LT(static_cast<double>(s4.samples), 1.6 * static_cast<double>(s1.samples));
}

TEST(Atlas, MoreThanOneHundredVolumesAtFullSize) {
    std::string dir = tu::temp_dir("atlas_full");
    tu::write_text(dir + "/a.json", R"({"data": {"ct": "phantom", "phantom": {"size": 96}, "atlas": {"parcels": 6}}, "render": {"size": [64, 64]}})");
    Scene s = build_scene(parse_scene(dir + "/a.json"));
    EXPECT_GE(s.plan.volumes.size(), 100u);
    Image im = render_scene(s);
    EXPECT_EQ(count_non_finite(im), 0u);
    EXPECT_EQ(count_outside(im, 0, 1), 0u);
}
