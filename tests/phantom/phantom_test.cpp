// The embedded pelvis phantom: determinism, geometry, labels, Hounsfield units, partial volume
// and coarse anatomy, checked the way a reader of the scan would.
#include "loaders/phantom/phantom.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <map>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include "plugin/base/error.h"

namespace mvr {
namespace {

PhantomOptions opts(int size, bool noise = true, unsigned seed = 1) {
    PhantomOptions o;
    o.size = size;
    o.noise = noise;
    o.seed = seed;
    return o;
}

// Generated once per configuration: the tests below share them.
const Phantom& phantom(int size, bool noise = true, unsigned seed = 1) {
    static std::map<std::tuple<int, bool, unsigned>, Phantom> cache;
    auto key = std::make_tuple(size, noise, seed);
    auto it = cache.find(key);
    if (it == cache.end())
        it = cache.emplace(key, make_pelvis_phantom(opts(size, noise, seed))).first;
    return it->second;
}

uint64_t fnv1a(const Grid& g) {
    uint64_t h = 1469598103934665603ull;
    for (uint8_t b : *g.data) {
        h ^= b;
        h *= 1099511628211ull;
    }
    return h;
}

int16_t hu_at(const Phantom& p, size_t v) { return p.ct.as<int16_t>()[v]; }
int label_at(const Phantom& p, size_t v) { return p.labels.as<uint8_t>()[v]; }

// Voxel index nearest to a world position (identity direction).
size_t voxel_near(const Grid& g, Vec3 w) {
    Vec3 o = g.origin(), s = g.spacing();
    int idx[3];
    for (int a = 0; a < 3; ++a) {
        idx[a] = static_cast<int>(std::lround((w[a] - o[a]) / s[a]));
        idx[a] = std::clamp(idx[a], 0, g.dims[a] - 1);
    }
    return g.index(idx[0], idx[1], idx[2]);
}

Vec3 world_of(const Grid& g, size_t v) {
    int nx = g.dims[0], ny = g.dims[1];
    int i = static_cast<int>(v % nx), j = static_cast<int>((v / nx) % ny);
    int k = static_cast<int>(v / (static_cast<size_t>(nx) * ny));
    return g.index_to_world.point({double(i), double(j), double(k)});
}

struct Stats {
    size_t count = 0;
    Vec3 sum, lo{1e9, 1e9, 1e9}, hi{-1e9, -1e9, -1e9};
    std::vector<int> hu;
    Vec3 mean() const { return sum / static_cast<double>(std::max<size_t>(count, 1)); }
    double median() {
        if (hu.empty()) return NAN;
        std::nth_element(hu.begin(), hu.begin() + hu.size() / 2, hu.end());
        return hu[hu.size() / 2];
    }
};

std::map<int, Stats> label_stats(const Phantom& p) {
    std::map<int, Stats> out;
    for (size_t v = 0; v < p.labels.voxel_count(); ++v) {
        Stats& s = out[label_at(p, v)];
        Vec3 w = world_of(p.ct, v);
        ++s.count;
        s.sum = s.sum + w;
        for (int a = 0; a < 3; ++a) {
            s.lo[a] = std::min(s.lo[a], w[a]);
            s.hi[a] = std::max(s.hi[a], w[a]);
        }
        s.hu.push_back(hu_at(p, v));
    }
    return out;
}

const std::set<int> kExpectedLabels = {0,  1,  2,  11, 12, 13, 14, 15, 16, 17, 18, 19, 20,
                                       21, 22, 23, 31, 32, 33, 34, 35, 36, 37, 41, 42, 43};

TEST(Phantom, SameOptionsGiveSameBytes) {
    Phantom a = make_pelvis_phantom(opts(64));
    Phantom b = make_pelvis_phantom(opts(64));
    EXPECT_EQ(fnv1a(a.ct), fnv1a(b.ct));
    EXPECT_EQ(fnv1a(a.labels), fnv1a(b.labels));
    // Guards the hash itself: the phantom is not constant.
    EXPECT_NE(fnv1a(a.ct), fnv1a(make_pelvis_phantom(opts(64, false)).ct));
}

TEST(Phantom, ThreadCountDoesNotChangeTheResult) {
    PhantomOptions one = opts(64), three = opts(64);
    one.threads = 1;
    three.threads = 3;
    Phantom a = make_pelvis_phantom(one);
    Phantom b = make_pelvis_phantom(three);
    EXPECT_EQ(fnv1a(a.ct), fnv1a(b.ct));
    EXPECT_EQ(fnv1a(a.labels), fnv1a(b.labels));
    EXPECT_EQ(fnv1a(a.ct), fnv1a(phantom(64).ct));
}

TEST(Phantom, SeedChangesOnlyTheNoise) {
    const Phantom& a = phantom(64, true, 1);
    const Phantom& b = phantom(64, true, 2);
    const Phantom& clean = phantom(64, false, 1);
    EXPECT_EQ(fnv1a(a.labels), fnv1a(b.labels));
    EXPECT_NE(fnv1a(a.ct), fnv1a(b.ct));
    size_t differ = 0;
    for (size_t v = 0; v < a.ct.voxel_count(); ++v) {
        int da = hu_at(a, v) - hu_at(clean, v), db = hu_at(b, v) - hu_at(clean, v);
        ASSERT_LE(std::abs(da), 19) << "voxel " << v;
        ASSERT_LE(std::abs(db), 19) << "voxel " << v;
        differ += da != db;
    }
    EXPECT_GT(differ, a.ct.voxel_count() / 10);
    // Without noise the seed is irrelevant.
    EXPECT_EQ(fnv1a(make_pelvis_phantom(opts(64, false, 7)).ct), fnv1a(clean.ct));
}

TEST(Phantom, NoiseIsSmallAndStaysInsideTheBody) {
    const Phantom& noisy = phantom(64, true, 1);
    const Phantom& clean = phantom(64, false, 1);
    double sum = 0, sum2 = 0;
    size_t n = 0, air_changed = 0, air = 0;
    for (size_t v = 0; v < noisy.ct.voxel_count(); ++v) {
        int d = hu_at(noisy, v) - hu_at(clean, v);
        int l = label_at(clean, v);
        if (l >= 11 && l <= 23) {
            sum += d;
            sum2 += double(d) * d;
            ++n;
        }
        if (hu_at(clean, v) == -1000) {
            ++air;
            air_changed += d != 0;
        }
    }
    ASSERT_GT(n, 1000u);
    double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
    EXPECT_NEAR(mean, 0.0, 1.0);
    EXPECT_GT(sd, 5.0);
    EXPECT_LT(sd, 10.0);
    ASSERT_GT(air, 10000u);
    EXPECT_EQ(air_changed, 0u);
}

TEST(Phantom, GridGeometryAndTypes) {
    const Phantom& p = phantom(64);
    EXPECT_EQ(p.ct.type, ScalarType::Int16);
    EXPECT_EQ(p.labels.type, ScalarType::UInt8);
    EXPECT_EQ(p.ct.rescale_slope, 1.0);
    EXPECT_EQ(p.ct.rescale_intercept, 0.0);
    EXPECT_TRUE(same_geometry(p.ct, p.labels));
    EXPECT_EQ(p.ct.dims, (std::array<int, 3>{64, 48, 67}));
    std::array<double, 9> dir = p.ct.direction();
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(dir[r * 3 + c], r == c ? 1.0 : 0.0, 1e-12);
    Vec3 s = p.ct.spacing();
    EXPECT_NEAR(s.x, 400.0 / 64, 1e-9);
    EXPECT_NEAR(s.y, s.x, 1e-9);
    EXPECT_NEAR(s.z, s.x, 1e-9);
    // Field of view about 400 x 300 x 420 mm, centred on the world origin.
    const double fov[3] = {400, 300, 420};
    for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(p.ct.dims[a] * s[a], fov[a], s[a]) << "axis " << a;
        EXPECT_NEAR(p.ct.origin()[a] + 0.5 * (p.ct.dims[a] - 1) * s[a], 0.0, 1e-9);
    }
}

TEST(Phantom, SizeScalesTheGridNotTheBody) {
    Phantom small = make_pelvis_phantom(opts(48, false));
    Phantom big = make_pelvis_phantom(opts(96, false));
    Vec3 ss = small.ct.spacing(), sb = big.ct.spacing();
    for (int a = 0; a < 3; ++a) {
        EXPECT_LE(std::abs(2 * small.ct.dims[a] - big.ct.dims[a]), 1) << "axis " << a;
        EXPECT_NEAR(ss[a], 2.0 * sb[a], 1e-9);
        EXPECT_NEAR(small.ct.dims[a] * ss[a], big.ct.dims[a] * sb[a], ss[a]);
    }
    // The same anatomy at both sizes: the volume of the femurs agrees within 15%.
    auto femur_ml = [](const Phantom& p) {
        size_t n = 0;
        for (size_t v = 0; v < p.labels.voxel_count(); ++v) n += label_at(p, v) == 34;
        Vec3 s = p.ct.spacing();
        return n * s.x * s.y * s.z / 1000.0;
    };
    double a = femur_ml(small), b = femur_ml(big);
    EXPECT_GT(b, 100.0);
    EXPECT_NEAR(a / b, 1.0, 0.15);
}

TEST(Phantom, RejectsSizesOutOfRange) {
    EXPECT_THROW(make_pelvis_phantom(opts(31)), Error);
    EXPECT_THROW(make_pelvis_phantom(opts(513)), Error);
}

TEST(Phantom, EveryListedLabelHasVoxelsAndNoOthers) {
    const Phantom& p = phantom(64);
    std::map<int, size_t> count;
    for (size_t v = 0; v < p.labels.voxel_count(); ++v) ++count[label_at(p, v)];
    std::set<int> listed;
    for (const LabelInfo& li : p.labels_info) {
        EXPECT_TRUE(listed.insert(li.value).second) << "duplicate " << li.value;
        EXPECT_GT(count[li.value], 0u) << li.name;
        for (double c : li.color) {
            EXPECT_GE(c, 0.0);
            EXPECT_LE(c, 1.0);
        }
        for (char ch : li.name) EXPECT_TRUE(std::islower(ch) || std::isdigit(ch) || ch == '_');
    }
    EXPECT_EQ(listed, kExpectedLabels);
    for (const auto& [value, n] : count)
        EXPECT_TRUE(listed.count(value)) << "stray label " << value;
}

TEST(Phantom, LabelNamesFollowTheTable) {
    const std::map<int, std::string> expected = {
        {1, "skin"},
        {2, "subcutaneous_fat"},
        {11, "gluteus_maximus_left"},
        {12, "gluteus_maximus_right"},
        {13, "gluteus_medius_left"},
        {14, "gluteus_medius_right"},
        {15, "iliopsoas_left"},
        {16, "iliopsoas_right"},
        {17, "quadriceps_left"},
        {18, "quadriceps_right"},
        {19, "hamstrings_left"},
        {20, "hamstrings_right"},
        {21, "adductors_left"},
        {22, "adductors_right"},
        {23, "rectus_abdominis"},
        {31, "hip_bone_left"},
        {32, "hip_bone_right"},
        {33, "sacrum"},
        {34, "femur_left"},
        {35, "femur_right"},
        {36, "coccyx"},
        {37, "vertebra_l5"},
        {41, "urinary_bladder"},
        {42, "small_bowel"},
        {43, "sigmoid_colon_rectum"},
    };
    const Phantom& p = phantom(64);
    for (const LabelInfo& li : p.labels_info) {
        if (li.value == 0) continue;
        ASSERT_TRUE(expected.count(li.value)) << li.value;
        EXPECT_EQ(li.name, expected.at(li.value));
    }
}

TEST(Phantom, LabelGroups) {
    std::vector<LabelGroup> g = phantom_label_groups();
    ASSERT_EQ(g.size(), 3u);
    EXPECT_EQ(g[0].name, "muscle");
    EXPECT_EQ(g[0].labels, (std::vector<int>{11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23}));
    EXPECT_EQ(g[1].name, "bone");
    EXPECT_EQ(g[1].labels, (std::vector<int>{31, 32, 33, 34, 35, 36, 37}));
    EXPECT_EQ(g[2].name, "organs");
    EXPECT_EQ(g[2].labels, (std::vector<int>{41, 42, 43}));
    for (const LabelGroup& grp : g)
        for (int l : grp.labels) EXPECT_TRUE(kExpectedLabels.count(l)) << l;
}

TEST(Phantom, HounsfieldUnitsLookLikeCt) {
    const Phantom& p = phantom(64);
    std::map<int, Stats> st = label_stats(p);
    for (int l = 11; l <= 23; ++l) {
        double m = st[l].median();
        EXPECT_GE(m, 30) << "muscle " << l;
        EXPECT_LE(m, 70) << "muscle " << l;
    }
    double fat = st[2].median();
    EXPECT_GE(fat, -130);
    EXPECT_LE(fat, -70);
    double bladder = st[41].median();
    EXPECT_GE(bladder, -5);
    EXPECT_LE(bladder, 25);
    EXPECT_EQ(st[0].median(), -1000);
    EXPECT_EQ(hu_at(p, 0), -1000);  // a corner: air, no table, no noise
    size_t cortical = 0, cancellous = 0, bone = 0;
    for (int l = 31; l <= 37; ++l) {
        for (int h : st[l].hu) {
            ++bone;
            cortical += h > 1000;
            cancellous += h >= 150 && h <= 500;
        }
    }
    EXPECT_GT(cortical, 100u);
    EXPECT_GT(cancellous, bone / 5);
    // Bowel gas and fluid.
    std::vector<int>& bowel = st[42].hu;
    EXPECT_GT(std::count_if(bowel.begin(), bowel.end(), [](int h) { return h < -500; }), 20);
    EXPECT_NEAR(st[42].median(), 20, 20);
}

TEST(Phantom, LeftAndRightAreMirrorImages) {
    const Phantom& p = phantom(64);
    std::map<int, size_t> count;
    for (size_t v = 0; v < p.labels.voxel_count(); ++v) ++count[label_at(p, v)];
    const int pairs[][2] = {{11, 12}, {13, 14}, {15, 16}, {17, 18},
                            {19, 20}, {21, 22}, {31, 32}, {34, 35}};
    for (const auto& pr : pairs) {
        double a = count[pr[0]], b = count[pr[1]];
        EXPECT_GT(a, 0);
        EXPECT_NEAR(a / b, 1.0, 0.05) << pr[0] << " vs " << pr[1];
    }
}

// Along a line from the air into the body the value must pass through intermediate values:
// edges are partial-volume ramps, not steps.
TEST(Phantom, SkinEdgeHasPartialVolume) {
    const Phantom& p = phantom(64, false);
    const Grid& g = p.ct;
    int rows = 0, ramps = 0;
    for (double z : {-150.0, -100.0, 0.0, 60.0, 100.0, 140.0, 180.0}) {
        for (double y : {-40.0, 0.0, 40.0}) {
            size_t start = voxel_near(g, {-200, y, z});
            int prev = hu_at(p, start);
            ASSERT_EQ(prev, -1000);
            for (int i = 1; i < g.dims[0] / 2; ++i) {
                int h = hu_at(p, start + i);
                if (h > -995) {
                    ++rows;
                    ramps += h > -900 && h < -200;
                    break;
                }
            }
        }
    }
    EXPECT_EQ(rows, 21);
    EXPECT_GE(ramps, 8);
}

TEST(Phantom, BoneEdgeHasPartialVolume) {
    const Phantom& p = phantom(128, false);
    const Grid& g = p.ct;
    const std::map<int, Stats> st = label_stats(p);
    Vec3 femur = st.at(34).mean();
    int edges = 0, ramps = 0;
    // Rows through the left femoral shaft at several heights, from the thigh's lateral side.
    for (double z = -180; z <= -80; z += 10) {
        size_t v = voxel_near(g, {femur.x + 60, femur.y, z});
        for (int step = 0; step < 40; ++step, --v) {
            if (hu_at(p, v) > 1000) {
                ++edges;
                int outer = hu_at(p, v + 1);  // the voxel just outside the cortex
                ramps += outer > 150 && outer < 900;
                break;
            }
        }
    }
    EXPECT_EQ(edges, 11);
    EXPECT_GE(ramps, 3);
}

TEST(Phantom, AnatomyIsWhereARadiologistExpectsIt) {
    const Phantom& p = phantom(64);
    std::map<int, Stats> st = label_stats(p);
    // Patient's left is +x (LPS).
    EXPECT_GT(st[34].mean().x, 40);
    EXPECT_LT(st[35].mean().x, -40);
    EXPECT_GT(st[31].mean().x, 20);
    EXPECT_LT(st[32].mean().x, -20);
    for (int l : {11, 13, 15, 17, 19, 21}) EXPECT_GT(st[l].mean().x, 0) << l;
    // Femurs below the hip bones; the iliac crests are the highest bone but L5.
    EXPECT_LT(st[34].mean().z, st[31].mean().z);
    EXPECT_LT(st[34].hi.z, st[31].hi.z);
    EXPECT_GT(st[37].mean().z, st[33].mean().z);
    EXPECT_LT(st[36].mean().z, st[33].mean().z);
    // Bladder in front of the sacrum and the rectum, bowel above the bladder.
    EXPECT_LT(st[41].mean().y, st[33].mean().y - 50);
    EXPECT_LT(st[41].mean().y, st[43].mean().y);
    EXPECT_GT(st[42].mean().z, st[41].hi.z);
    // Quadriceps in front of the hamstrings, gluteus maximus behind the femur.
    EXPECT_LT(st[17].mean().y, st[19].mean().y - 40);
    EXPECT_GT(st[11].mean().y, st[34].mean().y + 40);
    EXPECT_LT(st[23].mean().y, st[42].mean().y);
    // The femoral head (top 40 mm of the femur) sits inside the hip bone's bounding box.
    for (int side = 0; side < 2; ++side) {
        int femur = 34 + side, hip = 31 + side;
        Stats head;
        for (size_t v = 0; v < p.labels.voxel_count(); ++v) {
            if (label_at(p, v) != femur) continue;
            Vec3 w = world_of(p.ct, v);
            if (w.z < st[femur].hi.z - 40) continue;
            ++head.count;
            head.sum = head.sum + w;
        }
        Vec3 c = head.mean();
        for (int a = 0; a < 3; ++a) {
            EXPECT_GT(c[a], st[hip].lo[a]) << "side " << side << " axis " << a;
            EXPECT_LT(c[a], st[hip].hi[a]) << "side " << side << " axis " << a;
        }
    }
    // Two thighs below the groin: the midline is air at mid-thigh, tissue in the pelvis.
    EXPECT_EQ(label_at(p, voxel_near(p.labels, {0, 0, -150})), 0);
    EXPECT_NE(label_at(p, voxel_near(p.labels, {0, 0, 60})), 0);
    EXPECT_NE(label_at(p, voxel_near(p.labels, {95, 10, -150})), 0);
}

}  // namespace
}  // namespace mvr
