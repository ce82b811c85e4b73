// The vector and matrix types every part of mvr places volumes with.
#include <gtest/gtest.h>

#include <cmath>

#include "plugin/base/math.h"

using namespace mvr;

TEST(Math, RotationIsRightHandedAndOrthonormal) {
    const Mat4 r = Mat4::rotate(90, {0, 0, 1});
    const Vec3 x = r.vector({1, 0, 0});
    EXPECT_NEAR(x.x, 0, 1e-15);
    EXPECT_NEAR(x.y, 1, 1e-15) << "x turns to y about +z";
    const Mat4 a = Mat4::rotate(37, normalize(Vec3{1, 2, 3}));
    const Mat4 rtr = a * inverse(a);
    EXPECT_LT(max_abs_diff(rtr, Mat4::identity()), 1e-14);
    // Orthonormal: the inverse is the transpose.
    bool ok = false;
    const Mat4 inv = inverse(a, &ok);
    ASSERT_TRUE(ok);
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) EXPECT_NEAR(inv(i, j), a(j, i), 1e-14);
    // The axis is fixed.
    const Vec3 axis = normalize(Vec3{1, 2, 3});
    const Vec3 k = a.vector(axis);
    EXPECT_NEAR(length(k - axis), 0, 1e-14);
}

TEST(Math, AffineCompositionAppliesRightToLeft) {
    const Mat4 t = Mat4::translate({10, 0, 0}), s = Mat4::scale({2, 3, 4});
    const Vec3 p = (t * s).point({1, 1, 1});
    EXPECT_EQ(p.x, 12);
    EXPECT_EQ(p.y, 3);
    EXPECT_EQ(p.z, 4);
    EXPECT_TRUE((t * s).is_affine());
    EXPECT_EQ((t * s).vector({1, 1, 1}).x, 2) << "vectors ignore translation";
    const double v[16] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 0, 0, 0, 1};
    const Mat4 m = Mat4::from_row_major(v);
    EXPECT_EQ(m(0, 3), 4);
    EXPECT_EQ(m(2, 1), 10);
}

TEST(Math, SingularAndExtremeMatrices) {
    bool ok = true;
    Mat4 z = Mat4::scale({1, 0, 1});
    const Mat4 inv = inverse(z, &ok);
    EXPECT_FALSE(ok);
    EXPECT_LT(max_abs_diff(inv, Mat4::identity()), 0.0 + 1e-300) << "singular gives identity";
    // Tiny and huge spacings (1e-6 mm, 1e6 mm) invert to full precision.
    for (double s : {1e-6, 1e6}) {
        const Mat4 a = Mat4::translate({3, -2, 5}) * Mat4::scale({s, s * 2, s / 2});
        ok = false;
        const Mat4 b = inverse(a, &ok);
        ASSERT_TRUE(ok) << s;
        const Vec3 p{0.25, -7, 11};
        const Vec3 q = b.point(a.point(p));
        EXPECT_NEAR(length(q - p), 0, 1e-9) << s;
    }
    // Normalizing the zero vector is defined (zero), never NaN.
    const Vec3 n = normalize(Vec3{0, 0, 0});
    EXPECT_EQ(n.x, 0);
    EXPECT_FALSE(std::isnan(n.y));
    EXPECT_FALSE(Mat4::from_row_major(std::array<double, 16>{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 1}.data()).is_affine());
}
