// The numerical model in transfer_function.h: opacity per unit distance -> opacity of a step.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "transfer_functions/transfer_function.h"

namespace mvr {
namespace {

const double kOpacities[] = {1e-9, 1e-6, 0.001, 0.01, 0.1, 0.25, 0.5, 0.75, 0.9, 0.99, 0.999999};
const double kSteps[] = {1e-6, 0.001, 0.1, 0.25, 0.5, 1.0, 2.0, 3.7, 10.0, 100.0};
const double kUnits[] = {0.1, 0.5, 1.0, 2.0, 7.5};

TEST(TfNumerical, MatchesTheClosedFormOnAGrid) {
    for (double a : kOpacities)
        for (double ds : kSteps)
            for (double u : kUnits) {
                double expected = 1.0 - std::pow(1.0 - a, ds / u);
                double got = alphaFromOpacity(a, ds, u);
                EXPECT_NEAR(got, expected, 1e-12) << "a=" << a << " ds=" << ds << " u=" << u;
                EXPECT_GE(got, 0.0);
                EXPECT_LE(got, 1.0);
            }
}

TEST(TfNumerical, StepOfOneUnitHasTheGivenOpacity) {
    for (double a : kOpacities)
        for (double u : kUnits) EXPECT_NEAR(alphaFromOpacity(a, u, u), a, 1e-14) << a << " " << u;
}

TEST(TfNumerical, EdgeCases) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(alphaFromOpacity(1.0, 0.5, 1.0), 1.0);
    EXPECT_EQ(alphaFromOpacity(1.0, 1e-300, 1.0), 1.0);
    EXPECT_EQ(alphaFromOpacity(0.5, 0.0, 1.0), 0.0);
    EXPECT_EQ(alphaFromOpacity(1.0, 0.0, 1.0), 0.0);
    EXPECT_EQ(alphaFromOpacity(0.0, 5.0, 1.0), 0.0);
    for (double ds : {1e10, 1e300, std::numeric_limits<double>::max(), double(INFINITY)}) {
        double al = alphaFromOpacity(0.3, ds, 1.0);
        EXPECT_FALSE(std::isnan(al)) << ds;
        EXPECT_EQ(al, 1.0) << ds;
    }
    // A tiny unit distance makes ds / u overflow: still 1, not NaN.
    EXPECT_EQ(alphaFromOpacity(0.3, 1.0, 1e-320), 1.0);
    // Slightly out of range is clamped.
    EXPECT_EQ(alphaFromOpacity(1.0 + 1e-12, 0.5, 1.0), 1.0);
    EXPECT_EQ(alphaFromOpacity(2.0, 0.5, 1.0), 1.0);
    EXPECT_EQ(alphaFromOpacity(-1e-12, 0.5, 1.0), 0.0);
    EXPECT_EQ(alphaFromOpacity(-3.0, 0.5, 1.0), 0.0);
    EXPECT_EQ(alphaFromOpacity(nan, 0.5, 1.0), 0.0);
    EXPECT_EQ(alphaFromOpacity(0.5, nan, 1.0), 0.0);
    EXPECT_EQ(alphaFromOpacity(0.5, -1.0, 1.0), 0.0);
}

TEST(TfNumerical, TwoHalfStepsEqualOneFullStep) {
    for (double a : kOpacities)
        for (double ds : kSteps)
            for (double u : kUnits) {
                double a1 = alphaFromOpacity(a, ds / 2, u);
                double a2 = alphaFromOpacity(a, ds / 2, u);
                EXPECT_NEAR(1.0 - (1.0 - a1) * (1.0 - a2), alphaFromOpacity(a, ds, u), 1e-12)
                    << "a=" << a << " ds=" << ds << " u=" << u;
                // Unequal split too: 0.3 ds then 0.7 ds.
                double b1 = alphaFromOpacity(a, 0.3 * ds, u);
                double b2 = alphaFromOpacity(a, 0.7 * ds, u);
                EXPECT_NEAR(1.0 - (1.0 - b1) * (1.0 - b2), alphaFromOpacity(a, ds, u), 1e-12);
            }
}

TEST(TfNumerical, FloatAndDoubleAgree) {
    // Compared on the same (float) inputs: rounding 0.999999 to float changes 1 - a by 1%,
    // which is the input's precision, not the function's.
    for (double a : kOpacities)
        for (double ds : kSteps)
            for (double u : kUnits) {
                const float af = static_cast<float>(a), dsf = static_cast<float>(ds),
                            uf = static_cast<float>(u);
                float f = alphaFromOpacity(af, dsf, uf);
                EXPECT_NEAR(f, alphaFromOpacity(double(af), double(dsf), double(uf)), 1e-6)
                    << "a=" << a << " ds=" << ds << " u=" << u;
                EXPECT_GE(f, 0.0f);
                EXPECT_LE(f, 1.0f);
            }
    EXPECT_EQ(alphaFromOpacity(1.0f, 0.5f, 1.0f), 1.0f);
    EXPECT_EQ(alphaFromOpacity(std::numeric_limits<float>::quiet_NaN(), 0.5f, 1.0f), 0.0f);
    EXPECT_EQ(alphaFromOpacity(0.5f, 0.0f, 1.0f), 0.0f);
    EXPECT_EQ(alphaFromOpacity(0.5f, INFINITY, 1.0f), 1.0f);
}

TEST(TfNumerical, ExtinctionAgreesWithAlpha) {
    for (double a : kOpacities)
        for (double ds : kSteps)
            for (double u : kUnits) {
                double sigma = extinctionFromOpacity(a, u);
                EXPECT_NEAR(1.0 - std::exp(-sigma * ds), alphaFromOpacity(a, ds, u), 1e-12);
            }
    EXPECT_EQ(extinctionFromOpacity(0.0, 1.0), 0.0);
    EXPECT_TRUE(std::isinf(extinctionFromOpacity(1.0, 1.0)));
}

TEST(TfNumerical, FrontToBackCompositing) {
    double r = 0, g = 0, b = 0, a = 0;
    compositeFrontToBack(r, g, b, a, 1.0, 0.0, 0.0, 0.5);  // half-opaque red in front
    compositeFrontToBack(r, g, b, a, 0.0, 0.0, 1.0, 1.0);  // opaque blue behind
    EXPECT_DOUBLE_EQ(r, 0.5);
    EXPECT_DOUBLE_EQ(g, 0.0);
    EXPECT_DOUBLE_EQ(b, 0.5);
    EXPECT_DOUBLE_EQ(a, 1.0);
    // Compositing n equal sub-steps gives the opacity of the whole step.
    double cr = 0, cg = 0, cb = 0, acc = 0;
    for (int i = 0; i < 10; ++i)
        compositeFrontToBack(cr, cg, cb, acc, 1.0, 1.0, 1.0, alphaFromOpacity(0.4, 0.1, 1.0));
    EXPECT_NEAR(acc, alphaFromOpacity(0.4, 1.0, 1.0), 1e-12);
    EXPECT_NEAR(cr, acc, 1e-15);  // premultiplied white: colour equals opacity
}

}  // namespace
}  // namespace mvr
