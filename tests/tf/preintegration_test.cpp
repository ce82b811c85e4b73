// Pre-integration tables (transfer_functions/preintegration.h) against a brute-force
// integration of the emission-absorption ODE along a segment with a linear scalar.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "plugin/base/error.h"
#include "transfer_functions/preintegration.h"

namespace mvr {
namespace {

// Premultiplied colour and transmittance of the segment, 2e5 midpoint steps in double.
struct Brute {
    double C[3] = {0, 0, 0};
    double tau = 0;
};
Brute brute(const TransferFunction& tf, double sf, double sb, double len, int m = 200000) {
    Brute b;
    const double l = len / m;
    for (int k = 0; k < m; ++k) {
        double s = sf + (sb - sf) * (k + 0.5) / m;
        double a = std::clamp(tf.opacity_at(s), 0.0, 1.0);
        double t = a >= 1 ? 1e4 : -std::log1p(-a) / tf.unit_distance * l;
        Rgb c = tf.color_at(s);
        double T = std::exp(-b.tau), al = -std::expm1(-t);
        b.C[0] += T * al * c.r, b.C[1] += T * al * c.g, b.C[2] += T * al * c.b;
        b.tau += t;
    }
    return b;
}

void expect_segment(const PreintegrationTable& t, const TransferFunction& tf, double sf, double sb,
                    double len, double tol) {
    SegmentOptics s = preintegrated_segment(t, sf, sb, len);
    Brute b = brute(tf, sf, sb, len);
    double alpha = -std::expm1(-s.tau), alpha_b = -std::expm1(-b.tau);
    EXPECT_NEAR(alpha, alpha_b, tol) << "sf=" << sf << " sb=" << sb << " len=" << len;
    EXPECT_NEAR(s.r * alpha, b.C[0], tol) << "sf=" << sf << " sb=" << sb << " len=" << len;
    EXPECT_NEAR(s.g * alpha, b.C[1], tol) << "sf=" << sf << " sb=" << sb << " len=" << len;
    EXPECT_NEAR(s.b * alpha, b.C[2], tol) << "sf=" << sf << " sb=" << sb << " len=" << len;
}

TransferFunction step_tf(double at, double a) {
    TransferFunction tf;
    tf.color = {{0, 1, 0.5, 0.25}, {1, 1, 0.5, 0.25}};
    tf.opacity = {{0, 0}, {at, 0}, {at, a}, {1, a}};
    return tf;
}

TEST(Preintegration, ConstantTransferFunctionIsExact) {
    TransferFunction tf;
    tf.color = {{0, 0.2, 0.4, 0.6}, {1, 0.2, 0.4, 0.6}};
    tf.opacity = {{0, 0.3}, {1, 0.3}};
    tf.unit_distance = 2.0;
    auto t = build_preintegration_table(tf, 0.5, 64);
    for (double len : {0.0, 0.1, 0.5, 3.0}) {
        SegmentOptics s = preintegrated_segment(t, 0.2, 0.9, len);
        EXPECT_NEAR(s.tau, -std::log(0.7) * len / 2.0, 1e-6) << len;
        if (len > 0) {
            EXPECT_NEAR(s.g, 0.4, 1e-6);
        }
    }
}

TEST(Preintegration, StepFunctionIsIntegratedWhereverTheStepFalls) {
    // The step at 0.37 is crossed inside the segment: half-resolved sampling would be off by
    // up to sigma * len / 2; the table gives the optical depth of the part above the step.
    auto tf = step_tf(0.37, 0.6);
    auto t = build_preintegration_table(tf, 2.0, 256);
    const double sigma = -std::log(0.4);
    for (double sf : {0.0, 0.1, 0.3}) {
        for (double sb : {0.5, 0.8, 1.0}) {
            SegmentOptics s = preintegrated_segment(t, sf, sb, 2.0);
            double above = (sb - 0.37) / (sb - sf);
            EXPECT_NEAR(s.tau, sigma * 2.0 * above, 3e-3) << sf << " " << sb;
            EXPECT_NEAR(s.r, 1.0, 1e-6);
            EXPECT_NEAR(s.b, 0.25, 1e-6);
        }
    }
}

TEST(Preintegration, MatchesBruteForceWithSelfAttenuation) {
    // Colour and opacity both vary: the colour seen depends on the order inside the segment.
    TransferFunction tf;
    tf.color = {{0, 1, 0, 0}, {0.5, 0, 1, 0}, {1, 0, 0, 1}};
    tf.opacity = {{0, 0.0}, {0.3, 0.9}, {0.6, 0.2}, {1, 0.95}};
    auto t = build_preintegration_table(tf, 1.5, 256);
    for (double sf : {0.0, 0.25, 0.55, 1.0})
        for (double sb : {0.0, 0.3, 0.7, 1.0}) expect_segment(t, tf, sf, sb, 1.5, 4e-3);
    // A shorter segment (a partial step at a box end) scales the optical depth.
    expect_segment(t, tf, 0.1, 0.2, 0.4, 4e-3);
}

TEST(Preintegration, SegmentsReachingOutOfTheRangeAreSplit) {
    // The TF's points span [0.4, 0.6] only; outside it is constant. A segment from -1 to 2
    // crosses the whole range in its middle third.
    TransferFunction tf;
    tf.color = {{0.4, 1, 0, 0}, {0.6, 0, 0, 1}};
    tf.opacity = {{0.4, 0.1}, {0.5, 0.8}, {0.6, 0.3}};
    auto t = build_preintegration_table(tf, 1.0, 128);
    expect_segment(t, tf, -1.0, 2.0, 1.0, 3e-3);
    expect_segment(t, tf, 2.0, -1.0, 1.0, 3e-3);
    expect_segment(t, tf, 0.0, 0.5, 1.0, 3e-3);
    expect_segment(t, tf, 0.55, 5.0, 1.0, 3e-3);
    expect_segment(t, tf, -3.0, -1.0, 1.0, 1e-9);  // entirely below: constant, exact
}

TEST(Preintegration, OpaqueAndDegenerateInputsStayDefined) {
    auto tf = step_tf(0.5, 1.0);
    auto t = build_preintegration_table(tf, 1.0, 64);
    for (float v : t.e) EXPECT_TRUE(std::isfinite(v));
    SegmentOptics s = preintegrated_segment(t, 0.0, 1.0, 1.0);
    EXPECT_TRUE(std::isfinite(s.tau));
    EXPECT_GT(s.tau, 50.0);
    EXPECT_NEAR(s.r, 1.0, 1e-6);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(preintegrated_segment(t, nan, 1.0, 1.0).tau, 0.0);
    EXPECT_EQ(preintegrated_segment(t, 0.2, 0.9, 0.0).tau, 0.0);
    EXPECT_EQ(preintegrated_segment(t, 0.2, 0.2, 1.0).tau, 0.0);
    // A single-point TF: constant everywhere.
    TransferFunction one;
    one.color = {{3, 0.5, 0.5, 0.5}};
    one.opacity = {{3, 0.5}};
    auto t1 = build_preintegration_table(one, 1.0);
    EXPECT_EQ(t1.n, 1);
    EXPECT_NEAR(preintegrated_segment(t1, -100, 100, 2.0).tau, -2 * std::log(0.5), 1e-9);
    EXPECT_THROW(build_preintegration_table(one, 0.0), Error);
}

}  // namespace
}  // namespace mvr
