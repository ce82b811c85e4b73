// The transfer-function model: piecewise-linear lookup, clamping, and validate().
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "plugin/base/error.h"
#include "transfer_functions/transfer_function.h"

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

TransferFunction ramp() {
    TransferFunction tf;
    tf.name = "ramp";
    tf.opacity = {{0, 0}, {10, 1}, {20, 0.5}};
    tf.color = {{0, 0, 0, 0}, {10, 1, 0.5, 0}, {30, 0, 1, 1}};
    return tf;
}

TEST(TfModel, OpacityInterpolatesLinearly) {
    TransferFunction tf = ramp();
    EXPECT_DOUBLE_EQ(tf.opacity_at(0), 0.0);
    EXPECT_DOUBLE_EQ(tf.opacity_at(2.5), 0.25);
    EXPECT_DOUBLE_EQ(tf.opacity_at(5), 0.5);
    EXPECT_DOUBLE_EQ(tf.opacity_at(10), 1.0);
    EXPECT_DOUBLE_EQ(tf.opacity_at(15), 0.75);
    EXPECT_DOUBLE_EQ(tf.opacity_at(20), 0.5);
}

TEST(TfModel, OpacityClampsOutsideThePoints) {
    TransferFunction tf = ramp();
    EXPECT_DOUBLE_EQ(tf.opacity_at(-1e6), 0.0);
    EXPECT_DOUBLE_EQ(tf.opacity_at(-0.001), 0.0);
    EXPECT_DOUBLE_EQ(tf.opacity_at(20.001), 0.5);
    EXPECT_DOUBLE_EQ(tf.opacity_at(1e6), 0.5);
    EXPECT_DOUBLE_EQ(tf.opacity_at(INFINITY), 0.5);
    EXPECT_DOUBLE_EQ(tf.opacity_at(-INFINITY), 0.0);
}

TEST(TfModel, ColorInterpolatesPerChannelAndClamps) {
    TransferFunction tf = ramp();
    Rgb c = tf.color_at(2.5);
    EXPECT_DOUBLE_EQ(c.r, 0.25);
    EXPECT_DOUBLE_EQ(c.g, 0.125);
    EXPECT_DOUBLE_EQ(c.b, 0.0);
    c = tf.color_at(20);  // halfway between (10: 1, 0.5, 0) and (30: 0, 1, 1)
    EXPECT_DOUBLE_EQ(c.r, 0.5);
    EXPECT_DOUBLE_EQ(c.g, 0.75);
    EXPECT_DOUBLE_EQ(c.b, 0.5);
    c = tf.color_at(-50);
    EXPECT_DOUBLE_EQ(c.r + c.g + c.b, 0.0);
    c = tf.color_at(1000);
    EXPECT_DOUBLE_EQ(c.r, 0.0);
    EXPECT_DOUBLE_EQ(c.g, 1.0);
    EXPECT_DOUBLE_EQ(c.b, 1.0);
}

TEST(TfModel, NoColourPointsIsWhite) {
    TransferFunction tf;
    tf.opacity = {{0, 1}};
    Rgb c = tf.color_at(3);
    EXPECT_EQ(c.r, 1.0);
    EXPECT_EQ(c.g, 1.0);
    EXPECT_EQ(c.b, 1.0);
    EXPECT_DOUBLE_EQ(tf.opacity_at(-5), 1.0);  // a single point is a constant
}

TEST(TfModel, EqualXIsAStep) {
    TransferFunction tf;
    tf.opacity = {{0, 0}, {5, 0}, {5, 1}, {10, 1}};
    tf.validate("step");
    EXPECT_DOUBLE_EQ(tf.opacity_at(4.999), 0.0);
    EXPECT_DOUBLE_EQ(tf.opacity_at(5.001), 1.0);
}

TEST(TfModel, RangeAndMaxOpacity) {
    TransferFunction tf = ramp();
    double lo, hi;
    tf.range(&lo, &hi);
    EXPECT_EQ(lo, 0.0);
    EXPECT_EQ(hi, 30.0);
    EXPECT_DOUBLE_EQ(tf.max_opacity(12, 20), 0.9);
    EXPECT_DOUBLE_EQ(tf.max_opacity(0, 20), 1.0);
}

TEST(TfModel, ValidateAcceptsAGoodFunction) {
    EXPECT_EQ(error_of([] { ramp().validate("ok"); }), "<no error>");
}

TEST(TfModel, ValidateRejectsUnsortedPointsNamingThePoint) {
    TransferFunction tf = ramp();
    tf.opacity.push_back({15, 0.2});
    EXPECT_EQ(error_of([&] { tf.validate("tf.json"); }),
              "tf.json (transfer function \"ramp\"): opacity point 3 (x=15): points are not "
              "sorted (x=15 after x=20)");
    tf = ramp();
    tf.color[2].x = 5;
    std::string e = error_of([&] { tf.validate("src"); });
    EXPECT_NE(e.find("colour point 2 (x=5)"), std::string::npos) << e;
    EXPECT_NE(e.find("not sorted"), std::string::npos) << e;
}

TEST(TfModel, ValidateRejectsOutOfRangeValues) {
    TransferFunction tf = ramp();
    tf.opacity[1].a = 1.5;
    EXPECT_EQ(error_of([&] { tf.validate("s"); }),
              "s (transfer function \"ramp\"): opacity point 1 (x=10): opacity 1.5 is outside "
              "[0, 1]");
    tf = ramp();
    tf.opacity[0].a = -0.01;
    EXPECT_NE(error_of([&] { tf.validate("s"); }).find("opacity point 0 (x=0): opacity -0.01"),
              std::string::npos);
    tf = ramp();
    tf.color[1].g = 1.2;
    EXPECT_NE(error_of([&] {
                  tf.validate("s");
              }).find("colour point 1 (x=10): colour component 1.2 is outside [0, 1]"),
              std::string::npos);
}

TEST(TfModel, ValidateRejectsNaNAndInfinity) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    TransferFunction tf = ramp();
    tf.opacity[2].a = nan;
    EXPECT_NE(
        error_of([&] { tf.validate("s"); }).find("opacity point 2 (x=20): opacity is not a finite"),
        std::string::npos);
    tf = ramp();
    tf.opacity[1].x = nan;
    EXPECT_NE(
        error_of([&] { tf.validate("s"); }).find("opacity point 1 (x=nan): scalar value is not"),
        std::string::npos);
    tf = ramp();
    tf.opacity[2].x = INFINITY;
    EXPECT_NE(error_of([&] { tf.validate("s"); }).find("opacity point 2 (x=inf)"),
              std::string::npos);
    tf = ramp();
    tf.color[0].b = INFINITY;
    EXPECT_NE(
        error_of([&] { tf.validate("s"); }).find("colour point 0 (x=0): colour component is not"),
        std::string::npos);
    tf = ramp();
    tf.color[1].x = nan;
    EXPECT_NE(error_of([&] { tf.validate("s"); }).find("colour point 1 (x=nan)"),
              std::string::npos);
}

TEST(TfModel, ValidateRejectsBadUnitDistanceAndNoOpacity) {
    TransferFunction tf = ramp();
    for (double u : {0.0, -1.0, double(INFINITY), std::numeric_limits<double>::quiet_NaN()}) {
        tf.unit_distance = u;
        EXPECT_NE(error_of([&] { tf.validate("s"); }).find("unit distance must be a positive"),
                  std::string::npos)
            << u;
    }
    tf = ramp();
    tf.opacity.clear();
    EXPECT_EQ(error_of([&] { tf.validate("s"); }),
              "s (transfer function \"ramp\"): no opacity points");
}

}  // namespace
}  // namespace mvr
