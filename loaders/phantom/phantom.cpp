// The embedded default scene: a segmented CT of the pelvis and upper thighs.
//
// Every structure is a signed distance function (negative inside, millimetres, LPS world).
// A voxel's value is built by painting the structures from the outside in (air, skin, fat,
// muscles, bones, organs), each one covering what lies under it by the fraction of the voxel
// it fills; that fraction comes from the signed distance, so edges show the partial-volume
// ramp of a real scanner instead of a hard step. The label is the inner-most structure that
// fills at least half of the voxel.
//
// Only +, -, *, / and sqrt (all correctly rounded in IEEE arithmetic) are used per voxel,
// and the sines needed while building the anatomy come from a local polynomial, so the bytes
// do not depend on the machine's libm. Noise is an integer hash of the voxel index.
#include "loaders/phantom/phantom.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <thread>
#include <utility>
#include <vector>

#include "plugin/base/error.h"

namespace mvr {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kFar = 1e4;
constexpr double kAirHu = -1000.0;

// ---------------------------------------------------------------------------------------------
// Scalar helpers

double clampd(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }
double clamp01(double v) { return clampd(v, 0.0, 1.0); }
double lerp(double a, double b, double t) { return a + (b - a) * t; }
double sq(double v) { return v * v; }

// Hermite step from 0 at e0 to 1 at e1; e0 > e1 gives a falling step.
double smoothstep(double e0, double e1, double x) {
    double t = clamp01((x - e0) / (e1 - e0));
    return t * t * (3.0 - 2.0 * t);
}

// Union with a fillet of width k: joints between bone parts and the crotch look grown, not
// glued.
double smin(double a, double b, double k) {
    double h = std::max(k - std::fabs(a - b), 0.0) / k;
    return std::min(a, b) - h * h * k * 0.25;
}
// Intersection with rounded inner corners: muscle ends are blunt, not cut square.
double smax(double a, double b, double k) { return -smin(-a, -b, k); }

// Intersection of two roughly perpendicular surfaces (a body and a cutting plane) that stays a
// true distance outside the edge, so the partial-volume ramp there is not thinner than
// elsewhere.
double cut(double a, double b) {
    return (a > 0 && b > 0) ? std::sqrt(a * a + b * b) : std::max(a, b);
}

// A sine that gives the same bits everywhere: libm implementations may differ in the last
// place, and the phantom must be byte-identical across machines.
double det_sin(double x) {
    double turns = std::floor(x / (2.0 * kPi) + 0.5);
    x -= turns * 2.0 * kPi;
    if (x > 0.5 * kPi)
        x = kPi - x;
    else if (x < -0.5 * kPi)
        x = -kPi - x;
    double x2 = x * x, term = x, sum = x;
    for (int n = 1; n <= 9; ++n) {
        term *= -x2 / ((2.0 * n) * (2.0 * n + 1.0));
        sum += term;
    }
    return sum;
}

// ---------------------------------------------------------------------------------------------
// Deterministic noise

uint32_t mix32(uint32_t h) {
    h ^= h >> 16;
    h *= 0x7FEB352Du;
    h ^= h >> 15;
    h *= 0x846CA68Bu;
    h ^= h >> 16;
    return h;
}

uint32_t hash4(uint32_t a, uint32_t b, uint32_t c, uint32_t d) {
    uint32_t h = mix32(a + 0x9E3779B9u);
    h = mix32(h ^ (b + 0x7F4A7C15u));
    h = mix32(h ^ (c + 0x94D049BBu));
    return mix32(h ^ (d + 0x2545F491u));
}

double unit(uint32_t h) { return static_cast<double>(h >> 8) * (1.0 / 16777216.0); }

// Smooth lattice noise in [0, 1] over world millimetres: the texture of trabecular bone and
// of bowel content. It is part of the anatomy, so it ignores the seed and the voxel size.
double value_noise(const Vec3& p, double cell, uint32_t salt) {
    double fx = p.x / cell, fy = p.y / cell, fz = p.z / cell;
    double bx = std::floor(fx), by = std::floor(fy), bz = std::floor(fz);
    double tx = fx - bx, ty = fy - by, tz = fz - bz;
    tx = tx * tx * (3 - 2 * tx);
    ty = ty * ty * (3 - 2 * ty);
    tz = tz * tz * (3 - 2 * tz);
    uint32_t x0 = static_cast<uint32_t>(static_cast<int32_t>(bx));
    uint32_t y0 = static_cast<uint32_t>(static_cast<int32_t>(by));
    uint32_t z0 = static_cast<uint32_t>(static_cast<int32_t>(bz));
    double c[2][2][2];
    for (uint32_t dz = 0; dz < 2; ++dz)
        for (uint32_t dy = 0; dy < 2; ++dy)
            for (uint32_t dx = 0; dx < 2; ++dx)
                c[dz][dy][dx] = unit(hash4(x0 + dx, y0 + dy, z0 + dz, salt));
    double y00 = lerp(c[0][0][0], c[0][0][1], tx), y01 = lerp(c[0][1][0], c[0][1][1], tx);
    double y10 = lerp(c[1][0][0], c[1][0][1], tx), y11 = lerp(c[1][1][0], c[1][1][1], tx);
    return lerp(lerp(y00, y01, ty), lerp(y10, y11, ty), tz);
}

// ---------------------------------------------------------------------------------------------
// Bounding boxes (world or side-local millimetres)

struct Box {
    Vec3 lo{kFar, kFar, kFar}, hi{-kFar, -kFar, -kFar};

    static Box of(Vec3 a, Vec3 b) {
        Box r;
        r.lo = a;
        r.hi = b;
        return r;
    }
    void add(const Vec3& p, double r) {
        lo = {std::min(lo.x, p.x - r), std::min(lo.y, p.y - r), std::min(lo.z, p.z - r)};
        hi = {std::max(hi.x, p.x + r), std::max(hi.y, p.y + r), std::max(hi.z, p.z + r)};
    }
    void add(const Box& b) {
        add(b.lo, 0);
        add(b.hi, 0);
    }
    bool contains(const Vec3& p) const {
        return p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y && p.z >= lo.z &&
               p.z <= hi.z;
    }
    // Boxes of left-side structures are given in local coordinates (lx = side * x).
    Box mirrored(double side) const {
        if (side > 0) return *this;
        return of({-hi.x, lo.y, lo.z}, {-lo.x, hi.y, hi.z});
    }
};

// ---------------------------------------------------------------------------------------------
// Distance primitives

// Ellipse and ellipsoid distance by the first-order correction k0 (k0 - 1) / k1: exact on the
// surface and for circles and spheres, close to Euclidean nearby, which is all the
// partial-volume fraction and the fillets need.
double sd_ellipse(double u, double v, double a, double b) {
    double k0 = std::sqrt(sq(u / a) + sq(v / b));
    double k1 = std::sqrt(sq(u / (a * a)) + sq(v / (b * b)));
    if (k1 < 1e-12) return -std::min(a, b);
    return k0 * (k0 - 1.0) / k1;
}

double sd_ellipsoid(double x, double y, double z, double a, double b, double c) {
    double k0 = std::sqrt(sq(x / a) + sq(y / b) + sq(z / c));
    double k1 = std::sqrt(sq(x / (a * a)) + sq(y / (b * b)) + sq(z / (c * c)));
    if (k1 < 1e-12) return -std::min(a, std::min(b, c));
    return k0 * (k0 - 1.0) / k1;
}

// Parts of a composite are evaluated only near themselves; beyond kReach a part reports kFar.
// Unions with fillets up to 12 mm then stay exact wherever a layer can touch a voxel (the
// deepest layer offset, 6.5 mm, plus half of the coarsest voxel, 6.25 mm).
constexpr double kReach = 30.0;

struct Ellipsoid {
    Vec3 c, r;
    double operator()(const Vec3& p) const {
        double x = p.x - c.x, y = p.y - c.y, z = p.z - c.z;
        double rmax = std::max({r.x, r.y, r.z}), rmin = std::min({r.x, r.y, r.z});
        double m = rmax + kReach * rmax / rmin;
        if (std::fabs(x) > m || std::fabs(y) > m || std::fabs(z) > m) return kFar;
        return sd_ellipsoid(x, y, z, r.x, r.y, r.z);
    }
};

// A tube with an elliptic cross-section swept along a polyline: muscles, bowel, sacrum,
// bony rami. Radii (ru along the node frame's lateral axis, rv across it) and a free value
// `aux` are interpolated along each segment. Ends are rounded unless capped flat.
class Tube {
  public:
    struct Node {
        Vec3 p;
        double ru, rv;
        double aux = 0;
    };
    struct Hit {
        Vec3 axis;       // nearest point on the centre line
        double aux = 0;  // interpolated node value there
    };

    Tube() = default;
    Tube(const std::vector<Node>& nodes, Vec3 lateral, bool cap_start = false,
         bool cap_end = false) {
        if (nodes.size() < 2) fail("phantom: a tube needs two nodes");
        for (size_t n = 0; n + 1 < nodes.size(); ++n) {
            const Node& a = nodes[n];
            const Node& b = nodes[n + 1];
            Seg s;
            s.a = a.p;
            Vec3 d = b.p - a.p;
            s.len = length(d);
            s.t = d / s.len;
            Vec3 u = lateral - s.t * dot(lateral, s.t);
            if (length(u) < 1e-6) u = Vec3{0, 1, 0} - s.t * s.t.y;
            s.u = normalize(u);
            s.v = cross(s.t, s.u);
            s.ru0 = a.ru, s.ru1 = b.ru, s.rv0 = a.rv, s.rv1 = b.rv;
            s.aux0 = a.aux, s.aux1 = b.aux;
            s.round = a.ru == a.rv && b.ru == b.rv;
            s.cap0 = cap_start && n == 0;
            s.cap1 = cap_end && n + 2 == nodes.size();
            double rmax = std::max({a.ru, a.rv, b.ru, b.rv});
            double rmin = std::min({a.ru, a.rv, b.ru, b.rv});
            // The approximate ellipse distance grows at least rmin/rmax as fast as the true
            // one, so this margin holds every point closer than kReach.
            double m = rmax + kReach * rmax / rmin;
            s.reach.add(a.p, m);
            s.reach.add(b.p, m);
            double shell = rmax + 12.0 * rmax / rmin;
            bounds_.add(a.p, shell);
            bounds_.add(b.p, shell);
            reach_.add(s.reach);
            segs_.push_back(s);
        }
        build_cells();
    }

    // Distance to the tube; exact (to the ellipse approximation) below kReach, and at least
    // kReach beyond.
    double eval(const Vec3& p, Hit* hit = nullptr) const {
        if (!reach_.contains(p)) return kFar;
        const uint32_t* list = nullptr;
        uint32_t count = 0;
        if (!cells_.empty()) {
            int c[3];
            for (int a = 0; a < 3; ++a) {
                c[a] = static_cast<int>(std::floor((p[a] - grid_lo_[a]) / cell_));
                if (c[a] < 0 || c[a] >= cell_n_[a]) return kFar;
            }
            size_t ci = (static_cast<size_t>(c[2]) * cell_n_[1] + c[1]) * cell_n_[0] + c[0];
            list = items_.data() + cells_[ci];
            count = cells_[ci + 1] - cells_[ci];
        } else {
            count = static_cast<uint32_t>(segs_.size());
        }
        double best = kFar;
        for (uint32_t n = 0; n < count; ++n) {
            const Seg& s = segs_[list ? list[n] : n];
            if (!s.reach.contains(p)) continue;
            Vec3 w = p - s.a;
            double along = dot(w, s.t);
            double tc = clamp01(along / s.len);
            double ru = lerp(s.ru0, s.ru1, tc), rv = lerp(s.rv0, s.rv1, tc);
            Vec3 q = s.a + s.t * (tc * s.len);
            Vec3 r = p - q;
            double cu = dot(r, s.u), cv = dot(r, s.v);
            double d;
            bool at_start = s.cap0 && along < 0.5 * s.len;
            bool at_end = s.cap1 && along >= 0.5 * s.len;
            if (at_start || at_end) {
                double e = at_start ? -along : along - s.len;
                d = cut(sd_ellipse(cu, cv, ru, rv), e);
            } else if (s.round) {
                d = length(r) - ru;
            } else {
                d = sd_ellipsoid(cu, cv, along - tc * s.len, ru, rv, std::min(ru, rv));
            }
            if (d < best) {
                best = d;
                if (hit) {
                    hit->axis = q;
                    hit->aux = lerp(s.aux0, s.aux1, tc);
                }
            }
        }
        return best;
    }

    const Box& bounds() const { return bounds_; }

  private:
    struct Seg {
        Vec3 a, t, u, v;
        double len = 1;
        double ru0 = 1, ru1 = 1, rv0 = 1, rv1 = 1, aux0 = 0, aux1 = 0;
        bool round = false;  // circular section: plain capsule distance
        bool cap0 = false, cap1 = false;
        Box reach;
    };

    // Long tubes (bowel, psoas) get a uniform grid of segment lists so a voxel looks at a
    // handful of segments, not all of them.
    void build_cells() {
        if (segs_.size() <= 6) return;
        const Box& all = reach_;
        cell_ = 16.0;
        for (int a = 0; a < 3; ++a) {
            grid_lo_[a] = all.lo[a];
            cell_n_[a] = std::max(1, static_cast<int>(std::ceil((all.hi[a] - all.lo[a]) / cell_)));
        }
        size_t n = static_cast<size_t>(cell_n_[0]) * cell_n_[1] * cell_n_[2];
        std::vector<std::vector<uint32_t>> lists(n);
        for (uint32_t si = 0; si < segs_.size(); ++si) {
            const Box& b = segs_[si].reach;
            int lo[3], hi[3];
            for (int a = 0; a < 3; ++a) {
                lo[a] = std::max(0, static_cast<int>(std::floor((b.lo[a] - grid_lo_[a]) / cell_)));
                hi[a] = std::min(cell_n_[a] - 1,
                                 static_cast<int>(std::floor((b.hi[a] - grid_lo_[a]) / cell_)));
            }
            for (int z = lo[2]; z <= hi[2]; ++z)
                for (int y = lo[1]; y <= hi[1]; ++y)
                    for (int x = lo[0]; x <= hi[0]; ++x)
                        lists[(static_cast<size_t>(z) * cell_n_[1] + y) * cell_n_[0] + x].push_back(
                            si);
        }
        cells_.assign(n + 1, 0);
        for (size_t c = 0; c < n; ++c) {
            cells_[c + 1] = cells_[c] + static_cast<uint32_t>(lists[c].size());
            items_.insert(items_.end(), lists[c].begin(), lists[c].end());
        }
    }

    std::vector<Seg> segs_;
    Box bounds_, reach_;
    double cell_ = 16.0;
    Vec3 grid_lo_;
    int cell_n_[3] = {0, 0, 0};
    std::vector<uint32_t> cells_;  // offsets into items_, one past per cell
    std::vector<uint32_t> items_;
};

const Vec3 kLateral{1, 0, 0};
const Vec3 kAnterior{0, -1, 0};

Vec3 to_local(const Vec3& p, double side) { return {side * p.x, p.y, p.z}; }

// ---------------------------------------------------------------------------------------------
// Body outline: an elliptic trunk that ends at the perineum, two tapering thighs, joined with
// a fillet that makes the groin and the gluteal folds.

struct Body {
    static constexpr double kThighX = 93, kThighY = 12, kTrunkBottom = -35, kThighTop = -5;

    static double trunk_ax(double z) { return 175.0 - 17.0 * clamp01((z - 40.0) / 170.0); }
    // Posterior half deeper (buttocks), flattening towards the lower back.
    static double trunk_b(double y, double z) {
        return y >= 0 ? 124.0 - 12.0 * clamp01((z - 70.0) / 140.0) : 116.0;
    }
    static double thigh_ax(double z) { return 84.0 - 14.0 * clamp01((-40.0 - z) / 170.0); }
    // Own-side thigh as an infinite cylinder: the thigh compartments are clipped by it.
    static double thigh_cyl(double lx, double y, double z) {
        double a = thigh_ax(z);
        return sd_ellipse(lx - kThighX, y - kThighY, a, a + 2.0);
    }
    // Distance to the skin; `wall` gets the depth below the side walls alone. Inside a union
    // the trunk's flat bottom, hidden in the thighs, would otherwise make everything above
    // the groin look shallow, and muscles that lie a set depth under the skin (gluteus
    // maximus, rectus abdominis) would swell.
    static double sdf(const Vec3& p, double* wall = nullptr) {
        double side = sd_ellipse(p.x, p.y, trunk_ax(p.z), trunk_b(p.y, p.z));
        double top = p.z - kThighTop;
        double tl = thigh_cyl(p.x, p.y, p.z), tr = thigh_cyl(-p.x, p.y, p.z);
        double thighs = std::min(cut(tl, top), cut(tr, top));
        if (wall) *wall = smin(side, std::min(tl, tr), 30.0);
        return smin(cut(side, kTrunkBottom - p.z), thighs, 30.0);
    }
    // Subcutaneous fat: thicker over the buttocks and the lower belly than on the thighs.
    static double fat_thickness(const Vec3& p) {
        double trunk = 15.0 + 10.0 * smoothstep(10, 100, p.y) + 6.0 * smoothstep(-50, -110, p.y);
        double thigh = 11.0 + 5.0 * smoothstep(20, 90, p.y);
        return lerp(thigh, trunk, smoothstep(-65, -25, p.z));
    }
};

constexpr double kSkinMm = 2.5;

// ---------------------------------------------------------------------------------------------
// Femur (left, local coordinates)

struct Femur {
    Vec3 head{88, -5, 45};
    double head_r = 24;
    Vec3 neck_dir = normalize({-0.68, -0.10, 0.72});   // from the neck base towards the head
    Vec3 shaft_dir = normalize({-0.12, -0.02, -1.0});  // down the shaft: knees are medial
    Vec3 base;                                         // neck axis meets shaft axis
    Tube neck, shaft;
    Ellipsoid greater{{134, 12, 30}, {13, 19, 20}};
    Ellipsoid lesser{{110, 20, -12}, {9, 9, 11}};

    Femur() {
        base = head - neck_dir * 55.0;
        neck = Tube({{base, 13, 17}, {head - neck_dir * 8.0, 12, 14}}, kAnterior);
        auto at = [&](double t, double r) { return Tube::Node{base + shaft_dir * t, r, r}; };
        shaft = Tube({at(-18, 19), at(20, 18), at(55, 14.5), at(120, 14), at(320, 13.5)}, kLateral);
    }
    // Shaft axis position at height z, for the muscle compartments around it.
    void axis_at(double z, double* lx, double* y) const {
        double t = (z - base.z) / shaft_dir.z;
        *lx = base.x + shaft_dir.x * t;
        *y = base.y + shaft_dir.y * t;
    }
    double sdf(const Vec3& q) const {
        double d = smin(length(q - head) - head_r, neck.eval(q), 6.0);
        d = smin(d, shaft.eval(q), 12.0);
        d = smin(d, greater(q), 8.0);
        return smin(d, lesser(q), 5.0);
    }
};

// ---------------------------------------------------------------------------------------------
// Hip bone (left, local coordinates)

// The iliac wing is a plate bent along a vertical cone around (20, -30): its axial section is
// a quarter circle from the anterior superior spine (direction A) to the sacroiliac joint
// (direction P), its radius growing upwards so the wing flares out to the crest.
struct IliacWing {
    double cx = 20, cy = -30;
    double ax = 0.957826, ay = -0.287348;  // normalize(100, -30): towards the ASIS
    double px = 0.287348, py = 0.957826;   // normalize(30, 100): towards the SI joint

    struct At {
        double rho, qa, qp;  // distance from the axis and components along A and P
        double u;            // 0 at the anterior spine .. 1 at the sacroiliac joint
        double radius, thick, crest, bottom;
    };

    At at(const Vec3& q) const {
        At w;
        double x = q.x - cx, y = q.y - cy;
        w.rho = std::sqrt(x * x + y * y);
        w.qa = x * ax + y * ay;
        w.qp = x * px + y * py;
        double s = std::max(w.qa, 0.0) + std::max(w.qp, 0.0);
        w.u = s > 1e-9 ? clamp01(std::max(w.qp, 0.0) / s) : 0.5;
        w.radius = 78.0 + 0.35 * (q.z - 70.0);
        w.crest = 122.0 + 38.0 * (1.0 - sq(2.0 * w.u - 1.0));
        w.bottom = 50.0 + 26.0 * smoothstep(0.5, 0.92, w.u);
        w.thick = 7.0 + 20.0 * smoothstep(92, 58, q.z) +
                  5.0 * smoothstep(w.crest - 14, w.crest, q.z) + 10.0 * smoothstep(0.8, 1.0, w.u);
        return w;
    }
    // Distance to the part of the angular range between u0 and u1 (a wedge around the axis).
    double wedge(const At& w, double u0, double u1) const {
        // Rays at u: direction A (1 - u) + P u, expressed in the (A, P) basis.
        auto side_of = [&](double u) {
            double ra = 1.0 - u, rp = u, n = std::sqrt(ra * ra + rp * rp);
            return (ra * w.qp - rp * w.qa) / n;  // > 0 beyond the ray towards P
        };
        return std::max(-side_of(u0), side_of(u1));
    }
    double sdf(const Vec3& q) const {
        At w = at(q);
        double d = std::fabs(w.rho - w.radius) - 0.5 * w.thick;
        d = std::max(d, wedge(w, 0.0, 1.0));
        d = cut(d, q.z - w.crest);
        return cut(d, w.bottom - q.z);
    }
};

struct HipBone {
    IliacWing wing;
    Vec3 socket{88, -5, 45};                            // the femoral head's centre
    double socket_r = 25.5;                             // head plus joint space
    Vec3 rim_normal = normalize({0.68, -0.26, -0.68});  // acetabulum faces out, down, forward
    Tube posterior_column, ischiopubic_ramus, superior_ramus, brim, notch, spine;
    Ellipsoid tuberosity{{60, 28, -8}, {13, 17, 20}};
    Ellipsoid pubic_body{{13, -76, 20}, {10, 11, 20}};
    Ellipsoid si_block{{53, 68, 108}, {9, 20, 26}};

    HipBone() {
        posterior_column =
            Tube({{{82, 22, 55}, 15, 15}, {{76, 32, 25}, 14, 14}, {{64, 30, 0}, 14, 14}}, kLateral);
        ischiopubic_ramus = Tube({{{14, -72, 8}, 8, 8},
                                  {{30, -45, -8}, 7, 7},
                                  {{48, -10, -14}, 7, 7},
                                  {{60, 18, -12}, 9, 9}},
                                 kLateral);
        superior_ramus = Tube(
            {{{68, -28, 42}, 12, 12}, {{45, -58, 34}, 10, 10}, {{20, -75, 28}, 9, 9}}, kLateral);
        brim = Tube({{{49, 48, 96}, 7, 7},
                     {{56, 18, 74}, 6, 6},
                     {{60, -22, 52}, 6, 6},
                     {{45, -56, 38}, 6, 6}},
                    kLateral);
        notch =
            Tube({{{50, 62, 80}, 9, 9}, {{66, 45, 58}, 10, 10}, {{78, 34, 40}, 12, 12}}, kLateral);
        spine = Tube({{{68, 38, 25}, 6, 6}, {{52, 50, 20}, 3.5, 3.5}}, kLateral);
    }

    double sdf(const Vec3& q) const {
        double centre = length(q - socket);
        double cup = std::fabs(centre - 31.25) - 5.75;
        cup = std::max(cup, dot(q - socket, rim_normal) - 3.0);
        double d = smin(wing.sdf(q), cup, 6.0);
        d = smin(d, posterior_column.eval(q), 6.0);
        d = smin(d, tuberosity(q), 6.0);
        d = smin(d, ischiopubic_ramus.eval(q), 5.0);
        d = smin(d, superior_ramus.eval(q), 5.0);
        d = smin(d, cut(pubic_body(q), 2.5 - q.x), 5.0);
        d = smin(d, brim.eval(q), 4.0);
        d = smin(d, notch.eval(q), 6.0);
        d = smin(d, spine.eval(q), 3.0);
        d = smin(d, si_block(q), 6.0);
        d = std::max(d, socket_r - centre);  // the acetabular socket holds the head
        return std::max(d, 2.5 - q.x);       // symphysis: the two pubic bones do not touch
    }
};

// ---------------------------------------------------------------------------------------------
// Midline bones

struct Sacrum {
    Tube body, crest;
    Ellipsoid ala_l{{28, 50, 106}, {13, 20, 26}};
    Ellipsoid ala_r{{-28, 50, 106}, {13, 20, 26}};
    Tube coccyx;
    // L5: body, pedicles, laminae, spinous and transverse processes.
    Tube l5_body, l5_ped_l, l5_ped_r, l5_lamina, l5_spinous, l5_tp_l, l5_tp_r;

    Sacrum() {
        // The sacral curve is concave forwards; the first segment's direction sets the tilt
        // of the S1 endplate, and L5 sits on it across a disc.
        std::vector<Tube::Node> n = {{{0, 45, 120}, 42, 22},
                                     {{0, 55, 95}, 40, 20},
                                     {{0, 68, 70}, 34, 16},
                                     {{0, 80, 45}, 24, 13},
                                     {{0, 85, 25}, 14, 10}};
        body = Tube(n, kLateral, true, true);
        crest = Tube({{{0, 68, 118}, 5, 7}, {{0, 80, 90}, 5, 7}, {{0, 92, 55}, 4, 5}}, kLateral);
        coccyx = Tube({{{0, 87, 21}, 8, 7},
                       {{0, 85, 5}, 7, 6},
                       {{0, 79, -8}, 5.5, 5},
                       {{0, 71, -16}, 4, 3.5}},
                      kLateral, true, false);
        Vec3 up = normalize(n[0].p - n[1].p);  // normal of the S1 endplate
        Vec3 c5 = n[0].p + up * (11.0 + 13.5);
        l5_body =
            Tube({{c5 - up * 13.5, 25, 17.5}, {c5 + up * 13.5, 26, 18}}, kLateral, true, true);
        l5_ped_l = Tube({{{14, 50, 146}, 5.5, 5.5}, {{16, 70, 148}, 5.5, 5.5}}, kLateral);
        l5_ped_r = Tube({{{-14, 50, 146}, 5.5, 5.5}, {{-16, 70, 148}, 5.5, 5.5}}, kLateral);
        l5_lamina =
            Tube({{{-16, 72, 148}, 6, 6}, {{0, 79, 150}, 6, 6}, {{16, 72, 148}, 6, 6}}, kLateral);
        l5_spinous = Tube({{{0, 79, 150}, 4, 9}, {{0, 104, 142}, 4, 8}}, kLateral);
        l5_tp_l = Tube({{{16, 64, 148}, 6.5, 6.5}, {{52, 62, 152}, 5.5, 5.5}}, kLateral);
        l5_tp_r = Tube({{{-16, 64, 148}, 6.5, 6.5}, {{-52, 62, 152}, 5.5, 5.5}}, kLateral);
    }
    double sacrum_sdf(const Vec3& p) const {
        double d = smin(body.eval(p), std::min(ala_l(p), ala_r(p)), 8.0);
        return smin(d, crest.eval(p), 5.0);
    }
    double l5_sdf(const Vec3& p) const {
        double arch = std::min(std::min(l5_ped_l.eval(p), l5_ped_r.eval(p)), l5_lamina.eval(p));
        arch = smin(arch, l5_spinous.eval(p), 4.0);
        arch = smin(arch, std::min(l5_tp_l.eval(p), l5_tp_r.eval(p)), 4.0);
        return smin(l5_body.eval(p), arch, 4.0);
    }
};

// ---------------------------------------------------------------------------------------------
// Organs

// Small-bowel loops: a tube meandering in four layers of three rows each in the lower
// abdomen, right of the sigmoid; aux holds the gas level (mm above the centre line, negative
// = towards anterior, which is up for a supine patient).
std::vector<Tube::Node> small_bowel_path() {
    const double r_out = 13.0, r_in = 10.5;
    const double rows[3] = {-60.0, -31.0, -2.0};
    // Row ends: the posterior row stays clear of the psoas muscles, the left ends of the
    // sigmoid colon.
    const double right_end[3] = {-64.0, -36.0, -16.0}, left_end[3] = {10.0, 14.0, 16.0};
    const double layers[4] = {124.0, 155.0, 186.0, 217.0};
    std::vector<Vec3> pts;
    auto turn = [&](Vec3 a, Vec3 b, double out) {
        // Half an ellipse from a to b bulging by 9 mm beyond the row ends.
        for (int s = 1; s < 8; ++s) {
            double ang = kPi * s / 8.0, t = 0.5 * (1.0 - det_sin(ang + 0.5 * kPi));
            Vec3 p = a + (b - a) * t;
            p.x += out * 9.0 * det_sin(ang);
            pts.push_back(p);
        }
    };
    bool leftwards = true;
    for (int layer = 0; layer < 4; ++layer) {
        for (int r = 0; r < 3; ++r) {
            int row = layer % 2 == 0 ? r : 2 - r;
            double y = rows[row];
            double z = layers[layer] + 3.0 * (row - 1) * (layer % 2 == 0 ? 1.0 : -1.0);
            double x0 = leftwards ? right_end[row] : left_end[row];
            double x1 = leftwards ? left_end[row] : right_end[row];
            const int steps = 12;
            for (int s = 0; s <= steps; ++s) {
                double t = static_cast<double>(s) / steps;
                double x = lerp(x0, x1, t);
                double window = det_sin(kPi * t);  // zero at the row ends: turns stay round
                pts.push_back({x, y + 2.5 * window * det_sin(x / 11.0 + layer + row),
                               z + 4.0 * window * det_sin(x / 15.0 + 2.0 * row + 1.3 * layer)});
            }
            double out = leftwards ? 1.0 : -1.0;
            Vec3 end = pts.back();
            if (r < 2) {
                int next = layer % 2 == 0 ? r + 1 : 1 - r;
                double zn = layers[layer] + 3.0 * (next - 1) * (layer % 2 == 0 ? 1.0 : -1.0);
                Vec3 start{leftwards ? left_end[next] : right_end[next], rows[next], zn};
                turn(end, start, out);
            } else if (layer < 3) {
                double zn = layers[layer + 1] + 3.0 * (row - 1) * (layer % 2 == 0 ? -1.0 : 1.0);
                turn(end, {end.x, y, zn}, out);
            }
            leftwards = !leftwards;
        }
    }
    std::vector<Tube::Node> nodes;
    double s = 0;
    for (size_t n = 0; n < pts.size(); ++n) {
        if (n > 0) s += length(pts[n] - pts[n - 1]);
        // Gas gathers in stretches of the loop, floating on the fluid.
        double g = clamp01((det_sin(s / 37.0 + 0.7) - 0.2) / 0.8);
        nodes.push_back({pts[n], r_out, r_out, -r_in * (1.2 - g)});
    }
    return nodes;
}

// Anal canal, rectum along the sacral curve, then the sigmoid looping over the bladder to
// the left and up into the descending colon.
std::vector<Tube::Node> rectum_sigmoid_path() {
    const double none = -40.0;  // gas level beyond the lumen: no gas
    return {
        {{0, 48, -24}, 8, 8, none},   {{0, 50, -8}, 12, 12, none},  {{0, 52, 15}, 17, 17, none},
        {{0, 46, 40}, 18, 18, none},  {{0, 30, 65}, 17, 17, none},  {{0, 14, 88}, 16, 16, -12},
        {{10, 2, 95}, 16, 16, -6},    {{30, -22, 99}, 16, 16, -4},  {{45, -42, 100}, 16, 16, -9},
        {{55, -62, 112}, 16, 16, -3}, {{60, -58, 135}, 16, 16, -5}, {{75, -25, 150}, 16, 16, -12},
        {{85, 0, 170}, 17, 17, -6},   {{92, 15, 215}, 17, 17, -8}};
}

// ---------------------------------------------------------------------------------------------
// The scene: an ordered list of shapes, each giving its layers (outer first) at a point.

struct Layer {
    double d;
    double hu;
    int label;
};

struct Ctx {
    Vec3 p;
    double d_body;    // distance to the skin surface
    double d_fascia;  // distance to the deep fascia (under the subcutaneous fat)
    double d_wall;    // the same, measured from the side walls only (see Body::sdf)
    double half;      // half a voxel: layers further out than this do not touch the voxel
};

constexpr int kMaxLayers = 4;
using LayerFn = std::function<int(const Ctx&, Layer*)>;

struct Shape {
    Box box;
    LayerFn layers;
};

// Label values.
enum : int {
    kBackground = 0,
    kSkin = 1,
    kFat = 2,
    kGluteusMaximusL = 11,
    kGluteusMaximusR = 12,
    kGluteusMediusL = 13,
    kGluteusMediusR = 14,
    kIliopsoasL = 15,
    kIliopsoasR = 16,
    kQuadricepsL = 17,
    kQuadricepsR = 18,
    kHamstringsL = 19,
    kHamstringsR = 20,
    kAdductorsL = 21,
    kAdductorsR = 22,
    kRectusAbdominis = 23,
    kHipBoneL = 31,
    kHipBoneR = 32,
    kSacrum = 33,
    kFemurL = 34,
    kFemurR = 35,
    kCoccyx = 36,
    kVertebraL5 = 37,
    kBladder = 41,
    kSmallBowel = 42,
    kSigmoidRectum = 43,
};

// Hounsfield units of the materials.
constexpr double kSkinHu = 40, kFatHu = -100, kCorticalHu = 1500, kGasHu = -900;

struct Anatomy {
    Femur femur;
    HipBone hip;
    Sacrum sacrum;
    Ellipsoid bladder{{0, -40, 62}, {45, 35, 30}};
    Tube small_bowel{small_bowel_path(), kLateral};
    Tube rectum{rectum_sigmoid_path(), kLateral, true, false};
};

// An angular sector [t0, t1] (degrees, 0 = anterior, +90 = lateral, at most 180 wide) around
// the femoral shaft.
struct Sector {
    double c0, s0, c1, s1;
    Sector(double t0, double t1) {
        double r0 = t0 * kPi / 180.0, r1 = t1 * kPi / 180.0;
        c0 = det_sin(r0 + 0.5 * kPi), s0 = det_sin(r0);
        c1 = det_sin(r1 + 0.5 * kPi), s1 = det_sin(r1);
    }
};

// A thigh compartment: the sector inside the own thigh and under the fascia, with a thin fat
// septum between neighbours.
double thigh_sector(const Anatomy& an, const Vec3& q, double d_fascia, const Sector& s) {
    double fx, fy;
    an.femur.axis_at(q.z, &fx, &fy);
    double a = -(q.y - fy), l = q.x - fx;  // anterior and lateral offsets from the shaft
    // Signed distances to the two bounding rays, positive beyond them (towards larger angle).
    double beyond0 = s.c0 * l - s.s0 * a, beyond1 = s.c1 * l - s.s1 * a;
    double d = std::max(-beyond0, beyond1) + 1.5;
    d = std::max(d, Body::thigh_cyl(q.x, q.y, q.z) + Body::fat_thickness(q));
    return std::max(d, d_fascia);
}

// Cancellous bone: a spongy texture around `mean`, computed only where the layer touches the
// voxel.
double trabecular(const Vec3& p, double d, double half, double mean, double spread, uint32_t salt) {
    if (d >= half) return 0;
    return mean + spread * (value_noise(p, 3.0, salt) - 0.5);
}

std::vector<Shape> build_shapes(std::shared_ptr<const Anatomy> an) {
    std::vector<Shape> shapes;
    auto add = [&](Box box, LayerFn fn) { shapes.push_back({box, std::move(fn)}); };

    // Skin over subcutaneous fat; everything else is painted inside it.
    add(Box::of({-190, -135, -230}, {190, 135, 230}), [](const Ctx& c, Layer* out) {
        out[0] = {c.d_body, kSkinHu, kSkin};
        out[1] = {c.d_body + kSkinMm, kFatHu, kFat};
        return 2;
    });

    for (double side : {1.0, -1.0}) {
        bool left = side > 0;
        // Thigh compartments around the femoral shaft. Their upper ends follow the origins:
        // vastus lateralis climbs to the greater trochanter, the adductors hang from the
        // ischiopubic ramus, the hamstrings start below the ischial tuberosity.
        struct Compartment {
            double t0, t1;                      // sector, degrees (0 anterior, 90 lateral)
            double top, per_lx, per_y, lo, hi;  // top z = top + per_lx (lx-93) + per_y (y+72)
            double hu;
            int label;
        };
        const Compartment comps[3] = {
            {-60, 120, 22, 0.55, -0.25, 5, 42, 54, left ? kQuadricepsL : kQuadricepsR},
            {120, 205, -15, 0, 0, -15, -15, 50, left ? kHamstringsL : kHamstringsR},
            {205, 300, 26, 0, -0.2, 0, 24, 52, left ? kAdductorsL : kAdductorsR},
        };
        for (const Compartment& cm : comps) {
            Sector sector(cm.t0, cm.t1);
            bool adductors = cm.label == kAdductorsL || cm.label == kAdductorsR;
            Box b = Box::of({5, -82, -260}, {182, 104, cm.hi + 2});
            add(b.mirrored(side), [an, side, cm, sector, adductors](const Ctx& c, Layer* out) {
                Vec3 q = to_local(c.p, side);
                double d = thigh_sector(*an, q, c.d_fascia, sector);
                double top =
                    clampd(cm.top + cm.per_lx * (q.x - 93) + cm.per_y * (q.y + 72), cm.lo, cm.hi);
                d = smax(d, q.z - top, 16.0);
                if (adductors) d = std::max(d, 12.0 - q.x);
                out[0] = {d, cm.hu, cm.label};
                return 1;
            });
        }
    }

    for (double side : {1.0, -1.0}) {
        bool left = side > 0;
        // Gluteus maximus: a thick quadrilateral sheet under the fascia of the buttock, from
        // the sacrum and posterior iliac crest down and out to the femur.
        Vec3 up0{45, 95, 114}, up1{150, 30, 40};
        Vec3 lo0{12, 110, -10}, lo1{140, 40, -70};
        Vec3 n_up = normalize(cross(up1 - up0, {0, 1, 0}));
        Vec3 n_lo = normalize(cross(lo1 - lo0, {0, 1, 0}));
        if (n_up.z < 0) n_up = -n_up;
        if (n_lo.z < 0) n_lo = -n_lo;
        int gmax = left ? kGluteusMaximusL : kGluteusMaximusR;
        add(Box::of({6, -12, -100}, {184, 130, 156}).mirrored(side),
            [side, up0, lo0, n_up, n_lo, gmax](const Ctx& c, Layer* out) {
                Vec3 q = to_local(c.p, side);
                // Thickest over the buttock, thin where it wraps round to the trochanter.
                double thick = 24.0 + 22.0 * smoothstep(40, 105, q.y);
                double d = std::max(c.d_fascia, -(c.d_wall + thick));
                d = smax(d, dot(q - up0, n_up), 14.0);
                d = smax(d, -dot(q - lo0, n_lo), 14.0);
                // Medially it arises from the edge of the sacrum and coccyx, not behind them.
                d = std::max(d, lerp(12.0, 36.0, smoothstep(0, 60, q.z)) - q.x);
                d = std::max(d, -q.y);
                out[0] = {d, 48, gmax};
                return 1;
            });

        // Gluteus medius: a fan on the outer face of the iliac wing converging on the greater
        // trochanter.
        auto to_trochanter = std::make_shared<Tube>(
            std::vector<Tube::Node>{
                {{110, 0, 88}, 20, 20}, {{126, 10, 58}, 17, 17}, {{134, 12, 46}, 12, 12}},
            kLateral);
        int gmed = left ? kGluteusMediusL : kGluteusMediusR;
        add(Box::of({20, -80, 30}, {184, 118, 172}).mirrored(side),
            [an, side, to_trochanter, gmed](const Ctx& c, Layer* out) {
                Vec3 q = to_local(c.p, side);
                const IliacWing& w = an->hip.wing;
                IliacWing::At at = w.at(q);
                double outer = at.radius + 0.5 * at.thick;
                double d = std::max(outer + 0.8 - at.rho, at.rho - (outer + 26.0));
                d = std::max(d, w.wedge(at, 0.08, 0.9));
                d = std::max(d, q.z - (at.crest - 3.0));
                d = std::max(d, 58.0 - q.z);
                d = smin(d, to_trochanter->eval(q), 10.0);
                out[0] = {std::max(d, c.d_fascia), 52, gmed};
                return 1;
            });

        // Iliopsoas: psoas from beside the lumbar spine over the pelvic brim and the front of
        // the hip joint to the lesser trochanter, joined by iliacus lining the iliac fossa.
        auto psoas = std::make_shared<Tube>(std::vector<Tube::Node>{{{42, 24, 228}, 14, 17},
                                                                    {{45, 20, 185}, 16, 19},
                                                                    {{51, 13, 150}, 18, 20},
                                                                    {{60, 4, 118}, 19, 20},
                                                                    {{70, -14, 90}, 20, 20},
                                                                    {{79, -42, 62}, 19, 17},
                                                                    {{86, -50, 38}, 17, 15},
                                                                    {{94, -36, 12}, 16, 14},
                                                                    {{104, -10, -5}, 13, 13},
                                                                    {{110, 12, -14}, 9, 9}},
                                            kLateral);
        int ilio = left ? kIliopsoasL : kIliopsoasR;
        Box ib = psoas->bounds();
        ib.add(Box::of({20, -80, 55}, {150, 110, 165}));
        add(ib.mirrored(side), [an, side, psoas, ilio](const Ctx& c, Layer* out) {
            Vec3 q = to_local(c.p, side);
            const IliacWing& w = an->hip.wing;
            IliacWing::At at = w.at(q);
            double inner = at.radius - 0.5 * at.thick;
            double d = std::max(at.rho - (inner - 0.8), (inner - 16.0) - at.rho);
            d = std::max(d, w.wedge(at, 0.05, 0.8));
            d = std::max(d, q.z - (at.crest - 4.0));
            d = std::max(d, 62.0 - q.z);
            out[0] = {std::min(d, psoas->eval(q)), 50, ilio};
            return 1;
        });
    }

    // Rectus abdominis: two straps under the fascia of the lower anterior wall, apart at the
    // linea alba, narrowing to the pubic crest.
    add(Box::of({-72, -126, 18}, {72, -45, 230}), [](const Ctx& c, Layer* out) {
        const Vec3& p = c.p;
        double ax = std::fabs(p.x);
        double d = std::max(c.d_fascia, -(c.d_wall + 10.0));
        d = std::max(d, ax - std::min(56.0, 28.0 + 0.4 * (p.z - 28.0)));
        d = std::max(d, 6.0 - ax);
        d = std::max(d, 28.0 - p.z);
        d = std::max(d, p.y + 50.0);
        out[0] = {d, 46, kRectusAbdominis};
        return 1;
    });

    // Bones: cortical shell over a cancellous interior (fatty marrow in the femoral shaft).
    for (double side : {1.0, -1.0}) {
        bool left = side > 0;
        int femur = left ? kFemurL : kFemurR;
        add(Box::of({55, -48, -262}, {168, 52, 82}).mirrored(side),
            [an, side, femur](const Ctx& c, Layer* out) {
                Vec3 q = to_local(c.p, side);
                double d = an->femur.sdf(q);
                double shaft = smoothstep(-25, -70, q.z);
                double cortex = lerp(2.0, 6.5, shaft);
                double marrow = smoothstep(-30, -85, q.z);
                double inner = d + cortex, hu = 0;
                if (inner < c.half) {
                    double trabecular = 320 + 90 * (value_noise(q, 3.0, 11) - 0.5);
                    hu = lerp(trabecular, 20, marrow);
                }
                out[0] = {d, lerp(1350, 1700, shaft), femur};
                out[1] = {inner, hu, femur};
                return 2;
            });
        int hip = left ? kHipBoneL : kHipBoneR;
        add(Box::of({0, -102, -42}, {168, 118, 178}).mirrored(side),
            [an, side, hip](const Ctx& c, Layer* out) {
                Vec3 q = to_local(c.p, side);
                double d = an->hip.sdf(q);
                out[0] = {d, kCorticalHu - 50, hip};
                out[1] = {d + 2.2, trabecular(q, d + 2.2, c.half, 280, 90, 12), hip};
                return 2;
            });
    }
    add(Box::of({-62, 0, 12}, {62, 118, 142}), [an](const Ctx& c, Layer* out) {
        double d = an->sacrum.sacrum_sdf(c.p);
        out[0] = {d, 1350, kSacrum};
        out[1] = {d + 2.5, trabecular(c.p, d + 2.5, c.half, 250, 80, 13), kSacrum};
        return 2;
    });
    add(Box::of({-18, 55, -32}, {18, 104, 34}), [an](const Ctx& c, Layer* out) {
        double d = an->sacrum.coccyx.eval(c.p);
        out[0] = {d, 1300, kCoccyx};
        out[1] = {d + 2.0, 260, kCoccyx};
        return 2;
    });
    add(Box::of({-66, 0, 112}, {66, 122, 178}), [an](const Ctx& c, Layer* out) {
        double d = an->sacrum.l5_sdf(c.p);
        out[0] = {d, 1300, kVertebraL5};
        out[1] = {d + 2.5, trabecular(c.p, d + 2.5, c.half, 230, 80, 14), kVertebraL5};
        return 2;
    });

    // Organs.
    add(Box::of({-52, -82, 25}, {52, 2, 99}), [an](const Ctx& c, Layer* out) {
        double d = an->bladder(c.p);
        out[0] = {d, 40, kBladder};       // wall
        out[1] = {d + 3.0, 8, kBladder};  // urine
        return 2;
    });
    add(an->small_bowel.bounds(), [an](const Ctx& c, Layer* out) {
        Tube::Hit hit;
        double d = an->small_bowel.eval(c.p, &hit);
        double lumen = d + 2.5;  // wall
        out[0] = {d, 42, kSmallBowel};
        out[1] = {lumen, 18, kSmallBowel};
        out[2] = {std::max(lumen, c.p.y - (hit.axis.y + hit.aux)), kGasHu, kSmallBowel};
        return 3;
    });
    add(an->rectum.bounds(), [an](const Ctx& c, Layer* out) {
        Tube::Hit hit;
        double d = an->rectum.eval(c.p, &hit);
        double lumen = d + 3.0;
        // Faeces: mottled, with small trapped gas bubbles.
        double bubbles = smoothstep(0.72, 0.8, value_noise(c.p, 6.0, 21));
        out[0] = {d, 40, kSigmoidRectum};
        out[1] = {lumen, lerp(28, -800, bubbles), kSigmoidRectum};
        out[2] = {std::max(lumen, c.p.y - (hit.axis.y + hit.aux)), kGasHu, kSigmoidRectum};
        return 3;
    });
    return shapes;
}

std::vector<LabelInfo> label_table() {
    struct Row {
        int value;
        const char* name;
        double r, g, b;
    };
    static const Row rows[] = {
        {kBackground, "background", 0, 0, 0},
        {kSkin, "skin", 0.94, 0.76, 0.65},
        {kFat, "subcutaneous_fat", 0.98, 0.88, 0.55},
        {kGluteusMaximusL, "gluteus_maximus_left", 0.74, 0.20, 0.18},
        {kGluteusMaximusR, "gluteus_maximus_right", 0.74, 0.20, 0.18},
        {kGluteusMediusL, "gluteus_medius_left", 0.86, 0.33, 0.26},
        {kGluteusMediusR, "gluteus_medius_right", 0.86, 0.33, 0.26},
        {kIliopsoasL, "iliopsoas_left", 0.68, 0.24, 0.32},
        {kIliopsoasR, "iliopsoas_right", 0.68, 0.24, 0.32},
        {kQuadricepsL, "quadriceps_left", 0.80, 0.23, 0.20},
        {kQuadricepsR, "quadriceps_right", 0.80, 0.23, 0.20},
        {kHamstringsL, "hamstrings_left", 0.62, 0.16, 0.18},
        {kHamstringsR, "hamstrings_right", 0.62, 0.16, 0.18},
        {kAdductorsL, "adductors_left", 0.78, 0.36, 0.32},
        {kAdductorsR, "adductors_right", 0.78, 0.36, 0.32},
        {kRectusAbdominis, "rectus_abdominis", 0.72, 0.28, 0.22},
        {kHipBoneL, "hip_bone_left", 0.95, 0.92, 0.82},
        {kHipBoneR, "hip_bone_right", 0.95, 0.92, 0.82},
        {kSacrum, "sacrum", 0.92, 0.88, 0.76},
        {kFemurL, "femur_left", 0.97, 0.94, 0.86},
        {kFemurR, "femur_right", 0.97, 0.94, 0.86},
        {kCoccyx, "coccyx", 0.90, 0.86, 0.74},
        {kVertebraL5, "vertebra_l5", 0.93, 0.90, 0.80},
        {kBladder, "urinary_bladder", 0.95, 0.84, 0.28},
        {kSmallBowel, "small_bowel", 0.93, 0.58, 0.50},
        {kSigmoidRectum, "sigmoid_colon_rectum", 0.58, 0.40, 0.24},
    };
    std::vector<LabelInfo> out;
    for (const Row& r : rows) {
        LabelInfo li;
        li.value = r.value;
        li.name = r.name;
        li.color = {r.r, r.g, r.b};
        if (r.value == kBackground) {
            li.opacity = 0.0;
            li.visible = false;
        }
        out.push_back(li);
    }
    return out;
}

// `exhaustive` evaluates every shape at every voxel, skipping the bounding boxes and the
// outside-the-body shortcut: a check that the boxes lose nothing.
Phantom generate(const PhantomOptions& options, bool exhaustive, int threads) {
    if (options.size < 32 || options.size > 512)
        fail("phantom: size " + std::to_string(options.size) + " is outside 32..512");
    const int nx = options.size;
    const int ny = (3 * nx + 2) / 4;     // 300 mm of 400
    const int nz = (21 * nx + 10) / 20;  // 420 mm of 400
    const double sp = 400.0 / nx;
    const Vec3 origin{-0.5 * (nx - 1) * sp, -0.5 * (ny - 1) * sp, -0.5 * (nz - 1) * sp};
    const std::array<double, 9> identity{1, 0, 0, 0, 1, 0, 0, 0, 1};

    Phantom ph;
    for (Grid* g : {&ph.ct, &ph.labels}) {
        g->dims = {nx, ny, nz};
        g->set_geometry(origin, {sp, sp, sp}, identity);
        g->rescale_slope = 1.0;
        g->rescale_intercept = 0.0;
    }
    ph.ct.type = ScalarType::Int16;
    ph.labels.type = ScalarType::UInt8;
    ph.ct.allocate();
    ph.labels.allocate();
    ph.labels_info = label_table();

    auto anatomy = std::make_shared<const Anatomy>();
    const std::vector<Shape> shapes = build_shapes(anatomy);
    int16_t* ct = ph.ct.as<int16_t>();
    uint8_t* lab = ph.labels.as<uint8_t>();
    const double margin = sp;  // a shape reaches f > 0 up to half a voxel outside itself
    const bool noise = options.noise;
    const uint32_t seed = options.seed;

    std::atomic<int> next{0};
    auto work = [&]() {
        struct Cand {
            int shape, i0, i1;
        };
        std::vector<Cand> cands;
        Layer layers[kMaxLayers];
        for (int k = next++; k < nz; k = next++) {
            const double z = origin.z + k * sp;
            for (int j = 0; j < ny; ++j) {
                const double y = origin.y + j * sp;
                cands.clear();
                for (int s = 0; s < static_cast<int>(shapes.size()); ++s) {
                    const Box& b = shapes[s].box;
                    if (exhaustive) {
                        cands.push_back({s, 0, nx - 1});
                        continue;
                    }
                    if (z < b.lo.z - margin || z > b.hi.z + margin || y < b.lo.y - margin ||
                        y > b.hi.y + margin)
                        continue;
                    int i0 =
                        std::max(0, static_cast<int>(std::ceil((b.lo.x - margin - origin.x) / sp)));
                    int i1 = std::min(
                        nx - 1, static_cast<int>(std::floor((b.hi.x + margin - origin.x) / sp)));
                    if (i0 <= i1) cands.push_back({s, i0, i1});
                }
                size_t row = (static_cast<size_t>(k) * ny + j) * nx;
                for (int i = 0; i < nx; ++i) {
                    Ctx c;
                    c.p = {origin.x + i * sp, y, z};
                    double wall = 0;
                    c.d_body = Body::sdf(c.p, &wall);
                    if (!exhaustive && c.d_body >= 0.5 * sp) {
                        ct[row + i] = static_cast<int16_t>(kAirHu);
                        lab[row + i] = kBackground;
                        continue;
                    }
                    double fat = Body::fat_thickness(c.p);
                    c.d_fascia = c.d_body + fat;
                    c.d_wall = wall + fat;
                    c.half = 0.5 * sp;
                    // Paint from the inside out: what lies on top is seen first, and once a
                    // layer fills the voxel nothing under it matters.
                    double through = 1.0, acc = 0.0;
                    int label = kBackground;
                    bool labelled = false;
                    for (int n = static_cast<int>(cands.size()) - 1; n >= 0 && through > 0; --n) {
                        const Cand& cd = cands[n];
                        if (i < cd.i0 || i > cd.i1) continue;
                        int count = shapes[cd.shape].layers(c, layers);
                        for (int l = count - 1; l >= 0; --l) {
                            double f = clamp01(0.5 - layers[l].d / sp);
                            if (f <= 0) continue;
                            acc += through * f * layers[l].hu;
                            if (!labelled && f >= 0.5) {
                                label = layers[l].label;
                                labelled = true;
                            }
                            through *= 1.0 - f;
                            if (through <= 0) break;
                        }
                    }
                    double hu = acc + through * kAirHu;
                    if (noise) {
                        uint32_t h = hash4(static_cast<uint32_t>(i), static_cast<uint32_t>(j),
                                           static_cast<uint32_t>(k), seed);
                        // Triangular distribution, +-18 HU, std 7.3; none in the air around.
                        double n = (unit(h) + unit(mix32(h ^ 0xA511E9B3u)) - 1.0) * 18.0;
                        hu += (1.0 - through) * n;
                    }
                    ct[row + i] = static_cast<int16_t>(std::lround(clampd(hu, -1024, 3071)));
                    lab[row + i] = static_cast<uint8_t>(label);
                }
            }
        }
    };
    int n_threads =
        threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    n_threads = std::min({n_threads, 16, nz});
    std::vector<std::thread> pool;
    for (int t = 1; t < n_threads; ++t) pool.emplace_back(work);
    work();
    for (std::thread& t : pool) t.join();
    return ph;
}

}  // namespace

Phantom make_pelvis_phantom(const PhantomOptions& options) {
    return generate(options, false, options.threads);
}

std::vector<LabelGroup> phantom_label_groups() {
    return {{"muscle", {11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23}},
            {"bone", {31, 32, 33, 34, 35, 36, 37}},
            {"organs", {41, 42, 43}}};
}

}  // namespace mvr
