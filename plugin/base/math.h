// Small double-precision vector and matrix types shared by every part of mvr.
// Mat4 is row-major and acts on column vectors: p' = M * p.
#pragma once

#include <array>
#include <cmath>
#include <string>

namespace mvr {

struct Vec3 {
    double x = 0, y = 0, z = 0;
    constexpr Vec3() = default;
    constexpr Vec3(double x_, double y_, double z_) : x(x_), y(y_), z(z_) {}
    double operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
    double& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
};

inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator-(Vec3 a) { return {-a.x, -a.y, -a.z}; }
inline Vec3 operator*(Vec3 a, double s) { return {a.x * s, a.y * s, a.z * s}; }
inline Vec3 operator*(double s, Vec3 a) { return a * s; }
inline Vec3 operator/(Vec3 a, double s) { return {a.x / s, a.y / s, a.z / s}; }
inline double dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 cross(Vec3 a, Vec3 b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double length(Vec3 a) { return std::sqrt(dot(a, a)); }
inline Vec3 normalize(Vec3 a) {
    double l = length(a);
    return l > 0 ? a / l : Vec3{0, 0, 0};
}

struct Mat4 {
    std::array<double, 16> m{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};

    double operator()(int r, int c) const { return m[r * 4 + c]; }
    double& operator()(int r, int c) { return m[r * 4 + c]; }

    static Mat4 identity() { return Mat4{}; }
    static Mat4 translate(Vec3 t);
    static Mat4 scale(Vec3 s);
    // Rotation by `degrees` about `axis` (right-handed).
    static Mat4 rotate(double degrees, Vec3 axis);
    static Mat4 from_row_major(const double* v);

    Vec3 point(Vec3 p) const;   // applies translation
    Vec3 vector(Vec3 v) const;  // linear part only
    bool is_affine() const;     // last row is 0 0 0 1
    std::string str() const;
};

Mat4 operator*(const Mat4& a, const Mat4& b);
// Inverse of a general 4x4 matrix; ok=false (and identity) when singular.
Mat4 inverse(const Mat4& a, bool* ok = nullptr);
// Largest absolute element difference.
double max_abs_diff(const Mat4& a, const Mat4& b);

}  // namespace mvr
