// Image regression of the sample configs against stored baselines (tests/baselines/*.png),
// in linear RGB with stated tolerances. Set MVR_UPDATE_BASELINES=1 to rewrite the baselines
// (then look at them before committing). A failing test writes <name>_got.png and
// <name>_diff.png into the build tree.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "tests/test_util.h"
#include "ui/scene/png.h"
#include "ui/scene/scene.h"

using namespace mvr;
namespace tu = mvr::testing;
namespace fs = std::filesystem;

namespace {

struct Case {
    const char* config;
    double rmse;     // tolerances in linear RGB, 0..1
    double max_abs;
};

// 8-bit baselines: quantisation alone gives up to 0.5/255 per channel. The tolerances leave
// room for libm differences between machines, not for visible changes: one step of 1/255 is
// about the smallest change a person can see in a flat area.
const Case kCases[] = {
    {"default", 0.6 / 255, 3.0 / 255},          {"exploded", 0.6 / 255, 3.0 / 255},
    {"overlapped", 0.6 / 255, 3.0 / 255},       {"two_cubes", 0.6 / 255, 3.0 / 255},
    {"three_cubes", 0.6 / 255, 3.0 / 255},      {"two_cubes_overlap", 0.6 / 255, 3.0 / 255},
    {"real_mr_kmeans", 0.6 / 255, 3.0 / 255},   {"atlas", 0.6 / 255, 3.0 / 255},
};

Image render_small(const std::string& config, float bg[3]) {
    SceneDesc d = parse_scene(tu::source_path("sample_configs/" + config + ".json"));
    // Small and fast, same aspect as the config.
    double aspect = static_cast<double>(d.render.resolve().width) / d.render.resolve().height;
    d.render.height = 128;
    d.render.width = static_cast<int>(std::lround(128 * aspect));
    if (d.data.kind == DataDesc::Kind::Phantom) d.data.phantom.size = 64;
    if (d.data.kind == DataDesc::Kind::Cubes) d.data.cubes.size = 40;
    Scene s = build_scene(d);
    for (int c = 0; c < 3; ++c) bg[c] = s.desc.background[c];
    return render_scene(s);
}

void PrintTo(const Case& c, std::ostream* os) { *os << c.config; }

}  // namespace

class Regression : public ::testing::TestWithParam<Case> {};

TEST_P(Regression, MatchesBaseline) {
    const Case& c = GetParam();
    float bg[3];
    Image premult = render_small(c.config, bg);
    ASSERT_EQ(count_non_finite(premult), 0u);
    Image got = over_background(premult, bg);
    std::string base = tu::source_path(std::string("tests/baselines/") + c.config + ".png");
    if (std::getenv("MVR_UPDATE_BASELINES")) {
        write_png(premult, bg, base);
        GTEST_SKIP() << "baseline written: " << base;
    }
    ASSERT_TRUE(fs::exists(base)) << "no baseline " << base << " (run with MVR_UPDATE_BASELINES=1)";
    // Compare against the 8-bit quantised render, which is what the baseline holds.
    std::string tmp = tu::temp_dir("regression") + "/" + c.config + "_got.png";
    write_png(premult, bg, tmp);
    Image q = read_png(tmp);
    Image ref = read_png(base);
    ASSERT_EQ(q.width, ref.width);
    ASSERT_EQ(q.height, ref.height);
    ImageError e = image_error(got, ref);
    // The render is not empty: a regression that draws nothing must not pass by luck.
    double lit = 0;
    for (size_t p = 0; p < premult.pixel_count(); ++p) lit += premult.rgba[p * 4 + 3];
    EXPECT_GT(lit / premult.pixel_count(), 0.02) << "almost nothing rendered";
    if (e.rmse > c.rmse || e.max_abs > c.max_abs) {
        Image diff(got.width, got.height);
        for (size_t i = 0; i < got.rgba.size(); ++i)
            diff.rgba[i] = (i % 4 == 3) ? 1.0f : std::min(1.0f, 10.0f * std::fabs(got.rgba[i] - ref.rgba[i]));
        const float black[3] = {0, 0, 0};
        write_png(diff, black, tu::temp_dir("regression") + "/" + c.config + "_diff.png");
        ADD_FAILURE() << c.config << ": " << e.str() << " (tolerance rmse " << c.rmse << ", max "
                      << c.max_abs << "); got/diff images in " << tmp;
    }
}

INSTANTIATE_TEST_SUITE_P(SampleConfigs, Regression, ::testing::ValuesIn(kCases),
                         [](const ::testing::TestParamInfo<Case>& i) { return std::string(i.param.config); });
