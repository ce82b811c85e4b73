#include "math.h"

#include <cstdio>

namespace mvr {

Mat4 Mat4::translate(Vec3 t) {
    Mat4 r;
    r(0, 3) = t.x;
    r(1, 3) = t.y;
    r(2, 3) = t.z;
    return r;
}

Mat4 Mat4::scale(Vec3 s) {
    Mat4 r;
    r(0, 0) = s.x;
    r(1, 1) = s.y;
    r(2, 2) = s.z;
    return r;
}

Mat4 Mat4::rotate(double degrees, Vec3 axis) {
    Vec3 a = normalize(axis);
    double th = degrees * M_PI / 180.0;
    double c = std::cos(th), s = std::sin(th), t = 1 - c;
    Mat4 r;
    r(0, 0) = t * a.x * a.x + c;
    r(0, 1) = t * a.x * a.y - s * a.z;
    r(0, 2) = t * a.x * a.z + s * a.y;
    r(1, 0) = t * a.x * a.y + s * a.z;
    r(1, 1) = t * a.y * a.y + c;
    r(1, 2) = t * a.y * a.z - s * a.x;
    r(2, 0) = t * a.x * a.z - s * a.y;
    r(2, 1) = t * a.y * a.z + s * a.x;
    r(2, 2) = t * a.z * a.z + c;
    return r;
}

Mat4 Mat4::from_row_major(const double* v) {
    Mat4 r;
    for (int i = 0; i < 16; ++i) r.m[i] = v[i];
    return r;
}

Vec3 Mat4::point(Vec3 p) const {
    const auto& a = m;
    double x = a[0] * p.x + a[1] * p.y + a[2] * p.z + a[3];
    double y = a[4] * p.x + a[5] * p.y + a[6] * p.z + a[7];
    double z = a[8] * p.x + a[9] * p.y + a[10] * p.z + a[11];
    double w = a[12] * p.x + a[13] * p.y + a[14] * p.z + a[15];
    if (w != 1.0 && w != 0.0) return {x / w, y / w, z / w};
    return {x, y, z};
}

Vec3 Mat4::vector(Vec3 v) const {
    const auto& a = m;
    return {a[0] * v.x + a[1] * v.y + a[2] * v.z, a[4] * v.x + a[5] * v.y + a[6] * v.z,
            a[8] * v.x + a[9] * v.y + a[10] * v.z};
}

bool Mat4::is_affine() const {
    return m[12] == 0.0 && m[13] == 0.0 && m[14] == 0.0 && m[15] == 1.0;
}

std::string Mat4::str() const {
    std::string s;
    char buf[64];
    for (int r = 0; r < 4; ++r) {
        s += r == 0 ? "[" : " ";
        for (int c = 0; c < 4; ++c) {
            std::snprintf(buf, sizeof buf, "%s%.6g", c ? " " : "", (*this)(r, c));
            s += buf;
        }
        s += r == 3 ? "]" : ";";
    }
    return s;
}

Mat4 operator*(const Mat4& a, const Mat4& b) {
    Mat4 r;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) {
            double s = 0;
            for (int k = 0; k < 4; ++k) s += a(i, k) * b(k, j);
            r(i, j) = s;
        }
    return r;
}

Mat4 inverse(const Mat4& in, bool* ok) {
    // Gauss-Jordan elimination with partial pivoting.
    double a[4][8];
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) {
            a[i][j] = in(i, j);
            a[i][j + 4] = i == j ? 1.0 : 0.0;
        }
    for (int c = 0; c < 4; ++c) {
        int p = c;
        for (int r = c + 1; r < 4; ++r)
            if (std::fabs(a[r][c]) > std::fabs(a[p][c])) p = r;
        if (!(std::fabs(a[p][c]) > 1e-300)) {
            if (ok) *ok = false;
            return Mat4{};
        }
        if (p != c)
            for (int j = 0; j < 8; ++j) std::swap(a[p][j], a[c][j]);
        double d = a[c][c];
        for (int j = 0; j < 8; ++j) a[c][j] /= d;
        for (int r = 0; r < 4; ++r) {
            if (r == c) continue;
            double f = a[r][c];
            if (f == 0.0) continue;
            for (int j = 0; j < 8; ++j) a[r][j] -= f * a[c][j];
        }
    }
    Mat4 r;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) r(i, j) = a[i][j + 4];
    if (ok) *ok = true;
    return r;
}

double max_abs_diff(const Mat4& a, const Mat4& b) {
    double d = 0;
    for (int i = 0; i < 16; ++i) d = std::max(d, std::fabs(a.m[i] - b.m[i]));
    return d;
}

}  // namespace mvr
