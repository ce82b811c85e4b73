// The sampled transfer function every backend lays out (plugin/core/tf_table.h): its
// extinction integral against closed forms where the opacity reaches 1, the entry into an
// opaque stretch, and the stiff segment's depth and colour.
#include <gtest/gtest.h>

#include <cmath>

#include "plugin/core/tf_table.h"
#include "transfer_functions/preintegration.h"

using namespace mvr;

namespace {

TransferFunction tf_of(std::vector<OpacityPoint> op, double unit = 1.0) {
    TransferFunction tf;
    tf.color = {{0, 1, 1, 1}, {1000, 1, 1, 1}};
    tf.opacity = std::move(op);
    tf.unit_distance = unit;
    return tf;
}

}  // namespace

TEST(TfTable, MeanLogTransmittanceHasItsClosedForm) {
    EXPECT_NEAR(mean_log_transmittance(0, 1), 1.0, 1e-12);  // int_0^1 -ln v dv
    EXPECT_NEAR(mean_log_transmittance(1, 0), 1.0, 1e-12);
    EXPECT_NEAR(mean_log_transmittance(0.3, 0.3), -std::log1p(-0.3), 1e-12);
    // a from 0.5 to 1: (H(0) - H(0.5)) / 0.5 = 1 - ln 0.5.
    EXPECT_NEAR(mean_log_transmittance(0.5, 1), 1 - std::log(0.5), 1e-12);
    // Close ends (the one-logarithm midpoint) agree with the closed form H(0.3999) - H(0.4).
    auto H = [](double v) { return v * std::log(v) - v; };
    EXPECT_NEAR(mean_log_transmittance(0.6, 0.6001), (H(0.3999) - H(0.4)) / 1e-4, 1e-8);
    EXPECT_NEAR(mean_log_transmittance(0.6001, 0.6), mean_log_transmittance(0.6, 0.6001), 1e-15);
    EXPECT_TRUE(std::isinf(mean_log_transmittance(1, 1)));
}

TEST(TfTable, ExtinctionIntegralIsFiniteWhereTheOpacityReachesOne) {
    // a = s / 1000 over 0..1000: P over the whole range is (n - 1) / u (mean 1 per cell
    // coordinate), whatever n, and no cell is opaque.
    for (int n : {2, 17, 4096})
        for (double u : {1.0, 0.5}) {
            TfTable t = sample_tf_table(tf_of({{0, 0}, {1000, 1}}, u), 1, 0, 0.1, n);
            double p, o;
            t.prefix_at(n - 1, &p, &o);
            // (Cells whose opacity changes by under 1 % of 1 - a take the midpoint: 4e-6
            // relative each at most, biased low.)
            EXPECT_NEAR(p, (n - 1) / u, 1e-6 * (n - 1) / u) << n;
            EXPECT_EQ(o, 0.0);
            EXPECT_TRUE(t.any_opaque) << "beyond the top the end value, 1, is opaque";
            EXPECT_TRUE(t.any_stiff);
            // The segment through the whole ramp over 1 mm: optical depth 1 / u, exactly.
            EXPECT_NEAR(t.segment_depth(0, 1000, 1.0), 1.0 / u, 1e-6 / u) << n;
            // Its last 5 %: int_0^0.05 -ln v dv = 0.05 (1 - ln 0.05).
            EXPECT_NEAR(t.segment_depth(950, 1000, 0.05), 0.05 * (1 - std::log(0.05)) / u, 1e-6 / u) << n;
        }
}

TEST(TfTable, OpaqueStretchIsEnteredWhereItBegins) {
    // a rises to 1 at s = 500 and stays 1: cells from node 2048 on are opaque.
    TfTable t = sample_tf_table(tf_of({{0, 0}, {500, 1}, {1000, 1}}), 1, 0, 0.1, 4096);
    ASSERT_TRUE(t.any_opaque);
    const double x500 = 500 * t.k + t.k0;  // 2047.5
    const double e_up = t.opaque_entry(t.coord(100), t.coord(900));
    EXPECT_GE(e_up, x500);
    EXPECT_LE(e_up, x500 + 1);
    const double e_down = t.opaque_entry(t.coord(900), t.coord(100));
    EXPECT_DOUBLE_EQ(e_down, t.coord(900)) << "starting inside the stretch: at once";
    EXPECT_TRUE(std::isnan(t.opaque_entry(t.coord(100), t.coord(400)))) << "the ramp alone";
    // A segment from the ramp into the stretch is opaque; one inside the ramp is not.
    EXPECT_GE(t.segment_depth(450, 550, 0.1), 100.0);
    EXPECT_LT(t.segment_depth(100, 400, 0.1), 1.0);
}

TEST(TfTable, StiffSegmentStopsAtTheOpaqueStretchWithItsColour) {
    TransferFunction tf = tf_of({{0, 0}, {500, 1}, {1000, 1}});
    tf.color = {{0, 1, 0, 0}, {500, 1, 0, 0}, {500, 0, 0, 1}, {1000, 0, 0, 1}};
    TfTable t = sample_tf_table(tf, 1, 0, 1.0, 4096);
    // From s = 0 to 1000 over 2 mm: the ramp's first mm has optical depth 1, then opaque.
    StiffSegment o = stiff_segment(t, 0, 1000, 2.0);
    const double a = 1 - std::exp(-1.0);
    EXPECT_NEAR(o.tau, kOpaqueDepth, 1e-9);
    EXPECT_NEAR(o.r, a, 2e-3) << "the ramp's light, red";
    EXPECT_NEAR(o.b, 1 - a, 2e-3) << "the rest, the stretch's blue";
    EXPECT_NEAR(o.g, 0, 1e-6);
    // Inside the ramp only: its depth and its colour.
    StiffSegment r = stiff_segment(t, 0, 250, 0.5);
    EXPECT_NEAR(r.tau, 0.5 * mean_log_transmittance(0, 0.5), 1e-6);
    EXPECT_NEAR(r.r, 1, 1e-6);
    EXPECT_NEAR(r.b, 0, 1e-6);
}

TEST(TfTable, MaskScalesTheMeanOpacity) {
    EXPECT_DOUBLE_EQ(masked_depth(0.7, 1.0, 2.0, 1.0), 0.7);
    // Mean opacity per unit distance 1 - exp(-tau u / len), times m, back to a depth.
    const double tau = 0.7, len = 2.0, u = 0.5, m = 0.4;
    const double a = (1 - std::exp(-tau * u / len)) * m;
    EXPECT_NEAR(masked_depth(tau, m, len, u), -std::log(1 - a) * len / u, 1e-12);
    EXPECT_TRUE(std::isfinite(masked_depth(kOpaqueDepth, 0.999, len, u)));
}

// One key for the sampled table, whoever lays it out (the CPU's Lut, GL's rows): every input
// of sample_tf_table changes it, equal inputs give equal keys; the same for pre-integration.
TEST(TfTable, OneKeyForEveryInputOfTheTable) {
    TransferFunction tf;
    tf.color = {{0, 1, 0, 0}, {100, 0, 0, 1}};
    tf.opacity = {{0, 0}, {100, 0.5}};
    TransferFunction edited = tf;
    edited.opacity[1].a = 0.6;
    const std::string k = tf.cache_key();
    const std::string base = tf_table_key(k, 1, 0, 0.5, 4096);
    EXPECT_EQ(base, tf_table_key(tf.cache_key(), 1, 0, 0.5, 4096));
    EXPECT_NE(base, tf_table_key(edited.cache_key(), 1, 0, 0.5, 4096)) << "the TF";
    EXPECT_NE(base, tf_table_key(k, 2, 0, 0.5, 4096)) << "the rescale slope";
    EXPECT_NE(base, tf_table_key(k, 1, -1024, 0.5, 4096)) << "the rescale intercept";
    EXPECT_NE(base, tf_table_key(k, 1, 0, 0.25, 4096)) << "the step";
    EXPECT_NE(base, tf_table_key(k, 1, 0, 0.5, 64)) << "the entries";
    const std::string pre = preintegration_table_key(k, 0.5, 256);
    EXPECT_EQ(pre, preintegration_table_key(tf.cache_key(), 0.5, 256));
    EXPECT_NE(pre, preintegration_table_key(edited.cache_key(), 0.5, 256));
    EXPECT_NE(pre, preintegration_table_key(k, 1.0, 256));
    EXPECT_NE(pre, preintegration_table_key(k, 0.5, 128));
    EXPECT_NE(pre, base);
}
