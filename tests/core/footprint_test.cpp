// The footprint of boxes on the screen (plugin/core/footprint.h): the rectangles the GL
// backend draws instead of a full-viewport quad, and the outlines they are made of. Every pixel whose ray meets a box must lie in exactly one rectangle
// (a missed pixel would be a hole in the picture, a pixel in two would be blended twice),
// and pixels far from every box must be left out (the point of it). Pure arithmetic: the
// pictures themselves are compared with the CPU backend's in agreement_test.cpp. The CPU
// backend traces the pixels of the outlines' row spans, checked against contains() here.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "plugin/core/footprint.h"

using namespace mvr;

namespace {

// Pixels the checked cases had in alone and in shared regions (the tests below require both).
long long g_alone = 0, g_shared = 0;

// Ray (index space) against the box [lo, hi]: the slab test, in double.
bool hits(const Ray& r, const Mat4& world_to_index, const double lo[3], const double hi[3]) {
    Vec3 o = world_to_index.point(r.origin);
    Vec3 d = world_to_index.point(r.origin + r.dir) - o;
    double t0 = 0, t1 = INFINITY;
    for (int a = 0; a < 3; ++a) {
        if (d[a] == 0) {
            if (o[a] < lo[a] || o[a] > hi[a]) return false;
            continue;
        }
        double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
        t0 = std::max(t0, std::min(ta, tb));
        t1 = std::min(t1, std::max(ta, tb));
    }
    return t1 > t0;
}

struct Case {
    Camera cam;
    std::vector<Mat4> index_to_world;
    double lo[3] = {-0.5, -0.5, -0.5}, hi[3] = {19.5, 9.5, 29.5};
};

// How many rectangles hold each pixel (GL rows: y counted from the bottom).
std::vector<int> coverage(const std::vector<ScreenRect>& rects, int w, int h) {
    std::vector<int> n(static_cast<size_t>(w) * h, 0);
    for (const ScreenRect& r : rects) {
        EXPECT_GE(r.x0, 0);
        EXPECT_GE(r.y0, 0);
        EXPECT_LE(r.x1, w);
        EXPECT_LE(r.y1, h);
        EXPECT_LT(r.x0, r.x1);
        EXPECT_LT(r.y0, r.y1);
        for (int y = std::max(0, r.y0); y < std::min(h, r.y1); ++y)
            for (int x = std::max(0, r.x0); x < std::min(w, r.x1); ++x) ++n[static_cast<size_t>(y) * w + x];
    }
    return n;
}

// Checks the footprint of a case; returns the fraction of the viewport it covers.
double check(const Case& c, int w, int h) {
    std::vector<BoxCorners> boxes;
    for (const Mat4& m : c.index_to_world) boxes.push_back(box_corners(m, c.lo, c.hi));
    std::vector<ScreenRect> rects = footprint(c.cam, w, h, boxes);
    std::vector<int> n = coverage(rects, w, h);
    // The same tiles grouped by the boxes that see them (footprint_groups): per pixel, its
    // group (-1: none).
    const std::vector<FootprintGroup> groups = footprint_groups(c.cam, w, h, boxes);
    std::vector<int> owner(static_cast<size_t>(w) * h, -1);
    {
        std::vector<ScreenRect> all;
        for (const FootprintGroup& g : groups) {
            EXPECT_FALSE(g.boxes.empty());
            EXPECT_TRUE(std::is_sorted(g.boxes.begin(), g.boxes.end()));
            all.insert(all.end(), g.rects.begin(), g.rects.end());
        }
        EXPECT_EQ(coverage(all, w, h), n) << "the groups are not the footprint's tiles, each once";
        for (size_t gi = 0; gi < groups.size(); ++gi)
            for (const ScreenRect& r : groups[gi].rects)
                for (int y = r.y0; y < r.y1; ++y)
                    for (int x = r.x0; x < r.x1; ++x) owner[static_cast<size_t>(y) * w + x] = static_cast<int>(gi);
    }
    RayGenerator rg(c.cam, w, h);
    std::vector<Outline> outlines;
    for (const BoxCorners& b : boxes) outlines.push_back(project_outline(c.cam, w, h, b));
    long long covered = 0, hit = 0, outside = 0;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            int k = n[static_cast<size_t>(y) * w + x];
            EXPECT_LE(k, 1) << "pixel " << x << "," << y << " is in " << k << " rectangles";
            covered += k > 0;
            Ray r = rg.pixel_ray(x, h - 1 - y);  // mvr rows count from the top
            bool any = false;
            for (size_t b = 0; b < c.index_to_world.size(); ++b) {
                bool hit = hits(r, inverse(c.index_to_world[b]), c.lo, c.hi);
                any |= hit;
                if (hit) {
                    EXPECT_TRUE(outlines[b].contains(x + 0.5, y + 0.5, 1.0))
                        << "pixel " << x << "," << y << " sees box " << b << " outside its outline";
                }
                outside += !outlines[b].contains(x + 0.5, y + 0.5, 1.0);
                // The CPU backend's row spans hold the same pixels as contains() (up to rounding
                // at the span's ends).
                double xa = 0, xb = -1;
                const bool row = outlines[b].row_span(y + 0.5, 1.0, &xa, &xb);
                if (outlines[b].contains(x + 0.5, y + 0.5, 1.0)) {
                    EXPECT_TRUE(row && x + 0.5 >= xa - 1e-9 && x + 0.5 <= xb + 1e-9)
                        << "pixel " << x << "," << y << " is in outline " << b << " but not in its row's span";
                } else if (row && x + 0.5 > xa + 1e-9 && x + 0.5 < xb - 1e-9) {
                    ADD_FAILURE() << "pixel " << x << "," << y << " is in the row span of outline " << b
                                  << " but outside the outline";
                }
            }
            // A pixel of a group sees no box outside the group's set (the program drawn there
            // has only those volumes).
            const int who = owner[static_cast<size_t>(y) * w + x];
            if (who >= 0) {
                const std::vector<int>& set = groups[static_cast<size_t>(who)].boxes;
                for (size_t b = 0; b < c.index_to_world.size(); ++b)
                    if (std::find(set.begin(), set.end(), static_cast<int>(b)) == set.end() &&
                        hits(r, inverse(c.index_to_world[b]), c.lo, c.hi))
                        ADD_FAILURE() << "pixel " << x << "," << y << " sees box " << b << " outside its group";
                g_alone += set.size() == 1;
                g_shared += set.size() > 1;
            }
            if (any) {
                ++hit;
                EXPECT_EQ(k, 1) << "pixel " << x << "," << y << " sees a box but is not drawn";
            }
        }
    EXPECT_GT(hit, 0) << "the case must put a box on screen";
    if (!outlines[0].unbounded) {
        EXPECT_GT(outside, 0) << "an outline that holds every pixel tests nothing";
    }
    return double(covered) / (double(w) * h);
}

}  // namespace

TEST(Footprint, CoversEveryPixelThatSeesABoxOnceAndLittleElse) {
    g_alone = g_shared = 0;  // (counted by check(), for this test's trials only)
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-1, 1);
    for (int trial = 0; trial < 40; ++trial) {
        Case c;
        c.cam.parallel = trial % 3 == 0;
        c.cam.focal_point = {10, 5, 15};
        c.cam.position = c.cam.focal_point + normalize(Vec3{u(rng), u(rng), u(rng)}) * (120 + 60 * u(rng));
        c.cam.view_up = normalize(Vec3{u(rng), u(rng), 1});
        c.cam.parallel_scale = 40;
        int nboxes = 1 + trial % 3;
        for (int b = 0; b < nboxes; ++b) {
            Mat4 m = Mat4::translate(Vec3{25.0 * b * u(rng), 25.0 * b * u(rng), 20.0 * b}) *
                     Mat4::rotate(180 * u(rng), normalize(Vec3{u(rng), u(rng), u(rng) + 2})) *
                     Mat4::scale(Vec3{1 + 0.5 * u(rng), 1, 1.5});
            c.index_to_world.push_back(m);
        }
        SCOPED_TRACE("trial " + std::to_string(trial));
        check(c, 96 + trial % 5, 80);
    }
    // Overlapping and separate boxes among the trials: both kinds of region were checked.
    EXPECT_GT(g_alone, 0);
    EXPECT_GT(g_shared, 0);
}

// Two small boxes in opposite corners of a perspective view.
static Case two_far_boxes() {
    Case c;
    c.cam.focal_point = {0, 0, 0};
    c.cam.position = {0, 0, 400};
    c.cam.view_up = {0, 1, 0};
    c.index_to_world = {Mat4::translate(Vec3{-90, -90, 0}), Mat4::translate(Vec3{70, 70, 0})};
    return c;
}

TEST(Footprint, GroupsSplitSeparateBoxesFromOverlappingOnes) {
    // Two boxes far apart: one group per box, none with both.
    Case c = two_far_boxes();
    check(c, 256, 256);
    auto sets = [](const Case& k, int w, int h) {
        std::vector<BoxCorners> boxes;
        for (const Mat4& m : k.index_to_world) boxes.push_back(box_corners(m, k.lo, k.hi));
        std::vector<std::vector<int>> out;
        for (const FootprintGroup& g : footprint_groups(k.cam, w, h, boxes)) {
            EXPECT_GT(g.pixels(), 0);
            out.push_back(g.boxes);
        }
        std::sort(out.begin(), out.end());
        return out;
    };
    EXPECT_EQ(sets(c, 256, 256), (std::vector<std::vector<int>>{{0}, {1}}));
    // The same box twice: one group of both.
    Case same = c;
    same.index_to_world[1] = same.index_to_world[0];
    EXPECT_EQ(sets(same, 256, 256), (std::vector<std::vector<int>>{{0, 1}}));
    // A box reaching behind the camera covers the viewport: both where the other is.
    Case p = c;
    p.index_to_world = {Mat4::translate(Vec3{-10, -5, 390}), Mat4::translate(Vec3{70, 70, 0})};
    check(p, 64, 64);
    EXPECT_EQ(sets(p, 64, 64), (std::vector<std::vector<int>>{{0}, {0, 1}}));
}

TEST(Footprint, LeavesOutWhatNoVolumeProjectsTo) {
    // Two small boxes in opposite corners of the view: most of the viewport is left out.
    Case c = two_far_boxes();
    double frac = check(c, 256, 256);
    EXPECT_LT(frac, 0.12);
    // Parallel, one box seen face on: the footprint is its square plus at most a tile around.
    Case p;
    p.cam.parallel = true;
    p.cam.parallel_scale = 64;
    p.cam.focal_point = {0, 0, 0};
    p.cam.position = {0, 0, 100};
    p.index_to_world = {Mat4::translate(Vec3{-16, -16, -16})};
    p.hi[0] = p.hi[1] = p.hi[2] = 31.5;
    p.lo[0] = p.lo[1] = p.lo[2] = -0.5;
    frac = check(p, 128, 128);  // the box is 32 of 128 pixels wide: 1/16 of the viewport
    EXPECT_GT(frac, 1.0 / 16);
    EXPECT_LE(frac, (48.0 * 48.0) / (128.0 * 128.0));  // one 8-pixel tile on every side
}

TEST(Footprint, ABoxAroundOrBehindTheCameraCoversTheViewport) {
    Case c;
    c.cam.focal_point = {10, 5, 15};
    c.cam.position = {10, 5, 14};  // inside the box
    c.index_to_world = {Mat4::identity()};
    std::vector<BoxCorners> boxes{box_corners(c.index_to_world[0], c.lo, c.hi)};
    auto rects = footprint(c.cam, 64, 48, boxes);
    ASSERT_EQ(rects.size(), 1u);
    EXPECT_EQ(rects[0].pixels(), 64 * 48);
    check(c, 64, 48);
    // No boxes: nothing to draw.
    EXPECT_TRUE(footprint(c.cam, 64, 48, {}).empty());
}

TEST(Footprint, ABoxWhollyBehindTheCameraCoversNothing) {
    // Every corner behind the camera's plane: no ray in front of the camera meets the box, so
    // its outline is empty (not unbounded) and no pixel is drawn; one corner behind it and
    // the outline is the whole plane again.
    Case c;
    c.cam.position = {10, 5, -5};
    c.cam.focal_point = {10, 5, -20};  // looking away from the box (z from -0.5 to 29.5)
    c.index_to_world = {Mat4::identity()};
    const BoxCorners box = box_corners(c.index_to_world[0], c.lo, c.hi);
    const Outline o = project_outline(c.cam, 64, 48, box);
    EXPECT_FALSE(o.unbounded);
    EXPECT_TRUE(o.hull.empty());
    EXPECT_FALSE(o.contains(32, 24, 1.0));
    double x0, x1;
    EXPECT_FALSE(o.row_span(24, 1.0, &x0, &x1));
    EXPECT_TRUE(footprint(c.cam, 64, 48, {box}).empty());
    RayGenerator rg(c.cam, 64, 48);
    int hit = 0;
    for (int y = 0; y < 48; ++y)
        for (int x = 0; x < 64; ++x) hit += hits(rg.pixel_ray(x, y), inverse(c.index_to_world[0]), c.lo, c.hi);
    EXPECT_EQ(hit, 0);  // (the outline is right to be empty)
    c.cam.position = {10, 5, 0};  // the plane z = 0 cuts the box
    EXPECT_TRUE(project_outline(c.cam, 64, 48, box).unbounded);
    auto rects = footprint(c.cam, 64, 48, {box});
    ASSERT_EQ(rects.size(), 1u);
    EXPECT_EQ(rects[0].pixels(), 64 * 48);
}
