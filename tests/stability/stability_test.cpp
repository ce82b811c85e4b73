// The stability suite on the CPU backend: every stiff and extreme case gives a defined result
// (no NaN, no Inf, values in [0, 1]) within its stated tolerance of the closed form or the
// double-precision reference; order-independent modes stay so.
#include <gtest/gtest.h>

#include <set>

#include "ui/scene/stability.h"

using namespace mvr;

class Stability : public ::testing::TestWithParam<std::string> {};

TEST_P(Stability, CpuBackend) {
    for (const auto& c : stability_suite(false)) {
        if (c.name != GetParam()) continue;
        CheckResult r = check_case_cpu(c);
        EXPECT_EQ(r.non_finite, 0u);
        EXPECT_EQ(r.out_of_range, 0u);
        EXPECT_LE(r.max_error, c.tolerance) << c.expectation;
        EXPECT_TRUE(r.passed) << r.note;
        return;
    }
    FAIL() << "no case " << GetParam();
}

namespace {
std::vector<std::string> case_names() {
    std::vector<std::string> n;
    for (const auto& c : stability_suite(true)) n.push_back(c.name);
    return n;
}
}  // namespace

INSTANTIATE_TEST_SUITE_P(Suite, Stability, ::testing::ValuesIn(case_names()),
                         [](const ::testing::TestParamInfo<std::string>& i) {
                             std::string s = i.param;
                             for (char& ch : s)
                                 if (!isalnum(static_cast<unsigned char>(ch))) ch = '_';
                             return s;
                         });

TEST(StabilitySuite, CoversTheNamedCases) {
    std::set<std::string> names;
    for (const auto& c : stability_suite(true)) names.insert(c.name);
    for (const char* n : {"opacity_0.999_tiny_step", "opacity_1_huge_step", "step_tf", "rays_along_faces",
                          "ray_through_edge_and_corner", "camera_inside", "camera_far", "spacing_1e-3_mm",
                          "spacing_1e3_mm", "anisotropic_spacing", "volume_1x1x1", "one_slice", "absent_label",
                          "nan_voxels", "int16_full_range", "overlap_32_extinction", "overlap_100_weighted",
                          "long_ray_1e5_steps"})
        EXPECT_TRUE(names.count(n)) << n;
}

TEST(StabilitySuite, ATestThatCanFail) {
    // The check compares against the expectation: a wrong closed form must fail it.
    auto cases = stability_suite(true);
    StabilityCase c = cases.front();
    auto right = c.closed_form;
    c.closed_form = [right]() {
        Image im = right();
        for (float& v : im.rgba) v *= 0.9f;
        return im;
    };
    EXPECT_FALSE(check_case_cpu(c).passed);
}
