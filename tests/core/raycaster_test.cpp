// The CPU subspace ray caster against closed forms, its own reference and its invariants.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "plugin/base/error.h"
#include "plugin/core/raycaster.h"

using namespace mvr;

namespace {

std::shared_ptr<Grid> float_grid(int nx, int ny, int nz, double spacing,
                                 const std::function<float(int, int, int)>& f) {
    auto g = std::make_shared<Grid>();
    g->dims = {nx, ny, nz};
    g->type = ScalarType::Float32;
    g->index_to_world = Mat4::scale({spacing, spacing, spacing});
    g->allocate();
    float* p = g->as<float>();
    for (int k = 0; k < nz; ++k)
        for (int j = 0; j < ny; ++j)
            for (int i = 0; i < nx; ++i) p[g->index(i, j, k)] = f(i, j, k);
    return g;
}

TransferFunction constant_tf(double a, Rgb c, double unit = 1.0) {
    TransferFunction tf;
    tf.color = {{0, c.r, c.g, c.b}, {1, c.r, c.g, c.b}};
    tf.opacity = {{0, a}, {1, a}};
    tf.unit_distance = unit;
    return tf;
}

RenderVolume volume(std::shared_ptr<Grid> g, TransferFunction tf, Mat4 t = Mat4{},
                    std::string name = "v") {
    RenderVolume v;
    v.name = std::move(name);
    v.grid = std::move(g);
    v.crop = IndexBox::whole(*v.grid);
    v.tf = std::move(tf);
    v.transform = t;
    return v;
}

// A parallel camera looking along `dir` at `focus`.
Camera parallel_camera(Vec3 focus, Vec3 dir, Vec3 up, double scale) {
    Camera c;
    c.focal_point = focus;
    c.position = focus - normalize(dir) * 1000.0;
    c.view_up = up;
    c.parallel = true;
    c.parallel_scale = scale;
    return c;
}

RenderSettings settings(int w, int h, double ds) {
    RenderSettings s;
    s.width = w;
    s.height = h;
    s.sample_distance = ds;
    s.termination = 1.0;  // analytic tests integrate the whole ray
    return s;
}

}  // namespace

// A homogeneous slab: T = exp(-sigma L) = (1 - a)^(L / u) and C = c (1 - T), for every step
// and opacity, head-on and oblique, whatever the alignment of the samples to the faces.
TEST(Analytic, HomogeneousSlab) {
    auto g = float_grid(200, 200, 11, 1.0, [](int, int, int) { return 0.5f; });
    const double Lz = 10.0;  // voxel centres 0..10
    const Rgb col{0.8, 0.4, 0.2};
    for (double a : {0.01, 0.3, 0.9, 0.999, 1.0}) {
        for (double unit : {1.0, 2.5}) {
            for (double ds : {0.1, 0.37, 1.0, 2.5, 7.0}) {
                for (double deg : {0.0, 30.0, 55.0}) {
                    double th = deg * M_PI / 180;
                    Vec3 dir{std::sin(th), 0, std::cos(th)};
                    Camera cam = parallel_camera({100, 100, 5}, dir, {0, 1, 0}, 4);
                    auto v = volume(g, constant_tf(a, col, unit));
                    Image im = render_cpu({v}, cam, settings(9, 9, ds));
                    double L = Lz / std::cos(th);
                    double T = a >= 1 ? 0.0 : std::pow(1 - a, L / unit);
                    const float* p = im.pixel(4, 4);
                    SCOPED_TRACE("a=" + std::to_string(a) + " u=" + std::to_string(unit) +
                                 " ds=" + std::to_string(ds) + " angle=" + std::to_string(deg));
                    // Tolerance: float accumulation over up to ~160 samples.
                    EXPECT_NEAR(p[3], 1 - T, 2e-5);
                    EXPECT_NEAR(p[0], col.r * (1 - T), 2e-5);
                    EXPECT_NEAR(p[1], col.g * (1 - T), 2e-5);
                    EXPECT_NEAR(p[2], col.b * (1 - T), 2e-5);
                }
            }
        }
    }
}

// A linear ramp of opacity along the ray, a(t) = k t over [0, L], has the optical depth
//   tau = ((1 - kL) ln(1 - kL) / k + L) / u,
// which the midpoint rule of the sample segments approaches as O(ds^2).
TEST(Analytic, LinearRampAgainstClosedForm) {
    const int n = 41;  // z voxel centres 0..40
    const double L = n - 1;
    auto g = float_grid(8, 8, n, 1.0, [&](int, int, int k) { return static_cast<float>(k / L); });
    const double amax = 0.2;
    TransferFunction tf;
    tf.color = {{0, 1, 1, 1}, {1, 1, 1, 1}};
    tf.opacity = {{0, 0}, {1, amax}};
    auto v = volume(g, tf);
    Camera cam = parallel_camera({3.5, 3.5, 20}, {0, 0, 1}, {0, 1, 0}, 2);
    const double k = amax / L;
    const double tau = ((1 - k * L) * std::log(1 - k * L) / k + L) / tf.unit_distance;
    const double A = 1 - std::exp(-tau);
    double prev_err = 1;
    for (double ds : {2.0, 1.0, 0.5, 0.25}) {
        RenderSettings st = settings(5, 5, ds);
        st.lut_size = 1 << 16;
        Image im = render_cpu({v}, cam, st);
        double err = std::fabs(im.pixel(2, 2)[3] - A);
        SCOPED_TRACE("ds=" + std::to_string(ds));
        EXPECT_LT(err, 2e-3 * ds * ds + 2e-5);  // second order, stated: 2e-3 ds^2
        EXPECT_LE(err, prev_err + 1e-6);
        prev_err = err;
    }
}

TEST(Intervals, ParallelToFacesEdgesAndCorners) {
    Mat4 id;
    double lo[3] = {0, 0, 0}, hi[3] = {10, 10, 10};
    // Exactly in the plane of a face, parallel to it: inside the slab, no NaN.
    RayInterval a = intersect_volume(id, lo, hi, {0, 5, -5}, {0, 0, 1}, 1.0, 0, INFINITY);
    ASSERT_FALSE(a.empty());
    EXPECT_DOUBLE_EQ(a.t_in, 5);
    EXPECT_DOUBLE_EQ(a.t_out, 15);
    // Just outside the face plane: misses.
    EXPECT_TRUE(intersect_volume(id, lo, hi, {-1e-9, 5, -5}, {0, 0, 1}, 1.0, 0, INFINITY).empty());
    // Along an edge (two coordinates on face planes).
    RayInterval e = intersect_volume(id, lo, hi, {10, 10, -3}, {0, 0, 1}, 1.0, 0, INFINITY);
    EXPECT_FALSE(e.empty());
    EXPECT_TRUE(std::isfinite(e.t_in) && std::isfinite(e.t_out));
    // Through a corner only: zero length, empty, no NaN.
    Vec3 d = normalize({1, -1, -1});
    RayInterval c = intersect_volume(id, lo, hi, Vec3{10, 10, 0} - d * 5, d, 1.0, 0, INFINITY);
    EXPECT_TRUE(c.empty());
    // Camera inside: clipped at t = 0.
    RayInterval in = intersect_volume(id, lo, hi, {5, 5, 5}, {1, 0, 0}, 1.0, 0, INFINITY);
    EXPECT_DOUBLE_EQ(in.t_in, 0);
    EXPECT_DOUBLE_EQ(in.t_out, 5);
    // Negative zero direction components behave like zero.
    RayInterval nz = intersect_volume(id, lo, hi, {5, 5, -5}, {-0.0, -0.0, 1}, 1.0, 0, INFINITY);
    EXPECT_FALSE(nz.empty());
}

TEST(Intervals, RaysAlongFacesRenderWithoutNaN) {
    auto g = float_grid(10, 10, 10, 1.0, [](int i, int, int) { return i / 9.0f; });
    TransferFunction tf = constant_tf(0.999, {1, 0.5, 0.2});
    auto v = volume(g, tf);
    // A parallel camera whose pixel rays lie exactly in the planes x = 0 and x = 9.
    Camera cam = parallel_camera({4.5, 4.5, 4.5}, {0, 0, 1}, {0, 1, 0}, 4.5);
    RenderSettings st = settings(10, 10, 0.5);
    for (int px : {9, 10, 11}) {
        st.width = st.height = px;
        Image im = render_cpu({v}, cam, st);
        EXPECT_EQ(count_non_finite(im), 0u);
        EXPECT_EQ(count_outside(im, 0, 1), 0u);
    }
}

namespace {

// Three overlapping boxes with different transfer functions and transforms.
std::vector<RenderVolume> overlapping_three() {
    auto g = float_grid(24, 24, 24, 1.0, [](int i, int j, int k) {
        return static_cast<float>(0.5 + 0.5 * std::sin(0.4 * i) * std::cos(0.3 * j + 0.2 * k));
    });
    TransferFunction t1, t2, t3;
    t1.color = {{0, 1, 0, 0}, {1, 1, 1, 0}};
    t1.opacity = {{0, 0}, {1, 0.4}};
    t2.color = {{0, 0, 1, 0}, {1, 0, 0.5, 1}};
    t2.opacity = {{0, 0.3}, {1, 0.05}};
    t3.color = {{0, 0.2, 0.2, 1}, {1, 1, 1, 1}};
    t3.opacity = {{0, 0}, {0.5, 0.9}, {1, 0.1}};
    t3.unit_distance = 3;
    return {volume(g, t1, Mat4{}, "a"), volume(g, t2, Mat4::translate({6, 4, 3}), "b"),
            volume(g, t3, Mat4::translate({-3, 8, 5}) * Mat4::rotate(20, {1, 1, 0}), "c")};
}

Camera looking_at_three() {
    Camera c;
    c.focal_point = {12, 14, 14};
    c.position = {-40, -50, 60};
    c.view_up = {0, 0, 1};
    c.view_angle = 35;
    return c;
}

}  // namespace

TEST(Overlap, WeightedAndExtinctionAreOrderIndependent) {
    auto vols = overlapping_three();
    Camera cam = looking_at_three();
    for (OverlapMode m : {OverlapMode::Weighted, OverlapMode::Extinction}) {
        RenderSettings st = settings(48, 48, 0.7);
        st.overlap = m;
        std::vector<int> order = {0, 1, 2};
        Image first;
        do {
            std::vector<RenderVolume> v;
            for (int i : order) v.push_back(vols[i]);
            Image im = render_cpu(v, cam, st);
            if (first.rgba.empty()) {
                first = im;
                continue;
            }
            // Float summation order only: 1e-5.
            EXPECT_LE(image_error(im, first).max_abs, 1e-5) << overlap_name(m);
        } while (std::next_permutation(order.begin(), order.end()));
    }
    // Sequential depends on the order: the check above can see a difference.
    RenderSettings st = settings(48, 48, 0.7);
    st.overlap = OverlapMode::Sequential;
    Image a = render_cpu(vols, cam, st);
    Image b = render_cpu({vols[2], vols[1], vols[0]}, cam, st);
    EXPECT_GT(image_error(a, b).max_abs, 1e-3);
}

TEST(Overlap, ModesAgreeWhereVolumesDoNotOverlap) {
    auto vols = overlapping_three();
    vols[1].transform = Mat4::translate({40, 0, 0});
    vols[2].transform = Mat4::translate({0, 40, 0});
    ASSERT_FALSE(volumes_overlap(vols[0], vols[1]));
    Camera cam = looking_at_three();
    cam.focal_point = {30, 30, 12};
    cam.position = {-60, -80, 90};
    Image ref;
    for (OverlapMode m : {OverlapMode::Sequential, OverlapMode::Weighted, OverlapMode::Extinction}) {
        RenderSettings st = settings(48, 48, 0.7);
        st.overlap = m;
        Image im = render_cpu(vols, cam, st);
        if (ref.rgba.empty()) {
            ref = im;
            continue;
        }
        EXPECT_LE(image_error(im, ref).max_abs, 2e-6) << overlap_name(m);
    }
    // And where they do overlap the modes differ (so the check above can fail).
    auto over = overlapping_three();
    RenderSettings s1 = settings(48, 48, 0.7), s2 = s1;
    s1.overlap = OverlapMode::Sequential;
    s2.overlap = OverlapMode::Extinction;
    EXPECT_GT(image_error(render_cpu(over, looking_at_three(), s1),
                          render_cpu(over, looking_at_three(), s2)).max_abs, 1e-3);
}

TEST(Reference, CpuAgreesWithDoublePrecisionReference) {
    auto vols = overlapping_three();
    Camera cam = looking_at_three();
    for (OverlapMode m : {OverlapMode::Sequential, OverlapMode::Weighted, OverlapMode::Extinction}) {
        RenderSettings st = settings(40, 40, 0.5);
        st.overlap = m;
        Image cpu = render_cpu(vols, cam, st);
        Image ref = render_reference(vols, cam, st);
        ImageError e = image_error(cpu, ref);
        // The reference steps 8x finer with the exact transfer function: what remains is the
        // discretisation error of ds = 0.5 (measured: RMSE 1.5e-3..3.5e-3, max 0.02..0.05,
        // largest for sequential, whose in-slot order effect shrinks with the step).
        EXPECT_LT(e.rmse, 5e-3) << overlap_name(m) << " " << e.str();
        EXPECT_LT(e.max_abs, 6e-2) << overlap_name(m) << " " << e.str();
        std::printf("%s vs reference: %s\n", overlap_name(m), e.str().c_str());
        // Same step in the reference: only float vs double and the table remain.
        ReferenceSettings same;
        same.refine = 1;
        ImageError e1 = image_error(cpu, render_reference(vols, cam, st, same));
        EXPECT_LT(e1.max_abs, 2e-3) << overlap_name(m) << " " << e1.str();
    }
}

TEST(Subspaces, ImageDoesNotDependOnK) {
    auto vols = overlapping_three();
    Camera cam = looking_at_three();
    RenderSettings st = settings(40, 40, 0.5);
    st.termination = 0.95;
    Image ref;
    uint64_t samples_k1 = 0;
    for (int K : {1, 7, 32, 100}) {
        st.subspace_length = K;
        RenderStats stats;
        Image im = render_cpu(vols, cam, st, &stats);
        if (K == 1) {
            ref = im;
            samples_k1 = stats.samples;
            continue;
        }
        // Positions are stepped in float from each run's start, so only their rounding
        // differs between K: 2e-5.
        EXPECT_LE(image_error(im, ref).max_abs, 2e-5) << "K=" << K;
        // Larger subspaces sample a little past the termination point, never less.
        EXPECT_GE(stats.samples, samples_k1);
    }
}

TEST(Subspaces, EmptySpaceCostsNoSamples) {
    auto g = float_grid(20, 20, 20, 1.0, [](int i, int, int) { return i / 19.0f; });
    TransferFunction tf;
    tf.color = {{0, 1, 1, 1}, {1, 1, 1, 1}};
    tf.opacity = {{0, 0}, {1, 0.05}};
    Camera cam;
    cam.position = {-30, -40, -50};
    cam.focal_point = {60, 60, 60};
    cam.view_up = {0, 0, 1};
    cam.view_angle = 40;
    RenderSettings st = settings(32, 32, 0.5);
    st.subspace_length = 8;
    for (bool packets : {true, false})
    for (double gap : {0.5, 8.0}) {
        double off = 19 * (1 + gap);
        std::vector<RenderVolume> vols = {volume(g, tf), volume(g, tf, Mat4::translate({off, off, off}))};
        RenderStats stats;
        st.sample_array = !packets;
        render_cpu(vols, cam, st, &stats);
        EXPECT_EQ(stats.packet_rays > 0, packets);
        // Expected: exactly the samples of each volume's own interval on every ray.
        uint64_t expect = 0;
        RayGenerator rays(cam, st.width, st.height);
        for (int y = 0; y < st.height; ++y)
            for (int x = 0; x < st.width; ++x)
                for (const auto& v : vols) {
                    double lo[3], hi[3];
                    v.index_bounds(lo, hi);
                    Ray r = rays.pixel_ray(x, y);
                    RayInterval iv = intersect_volume(inverse(v.index_to_world()), lo, hi,
                                                      r.origin, r.dir, st.sample_distance, 0, INFINITY);
                    if (!iv.empty()) expect += static_cast<uint64_t>(iv.k_end - iv.k_begin + 1);
                }
        EXPECT_EQ(stats.samples, expect) << "gap " << gap << (packets ? ", packets" : ", per ray");
        if (gap > 1) {
            EXPECT_GT(stats.samples_jumped, 0u);  // the empty stretch was jumped, not walked
            if (!packets) {
                EXPECT_GT(stats.subspaces_skipped, 0u);
            }
        }
    }
}

TEST(Threads, ResultDoesNotDependOnThreadCount) {
    // Each thread takes its own run of tiles, then the last ones of the fullest other run:
    // every tile must be drawn once, with more threads than tiles too, and a reference
    // render (rows, not tiles) as well.
    auto vols = overlapping_three();
    for (const int size : {37, 150}) {
        RenderSettings st = settings(size, size * 29 / 37, 0.6);
        st.threads = 1;
        RenderStats s1;
        Image a = render_cpu(vols, looking_at_three(), st, &s1);
        EXPECT_GT(s1.pixels_traced, 0u);
        for (const int threads : {2, 3, 7, 64}) {
            st.threads = threads;
            RenderStats sn;
            Image b = render_cpu(vols, looking_at_three(), st, &sn);
            EXPECT_EQ(a.rgba, b.rgba) << size << " px, " << threads << " threads";
            EXPECT_EQ(sn.pixels_traced, s1.pixels_traced) << size << " px, " << threads << " threads";
            EXPECT_EQ(sn.samples, s1.samples) << size << " px, " << threads << " threads";
        }
    }
    RenderSettings st = settings(23, 17, 0.6);
    st.threads = 1;
    Image r1 = render_reference(vols, looking_at_three(), st);
    st.threads = 5;
    Image r5 = render_reference(vols, looking_at_three(), st);
    EXPECT_EQ(r1.rgba, r5.rgba);
}

// The worker threads kept between frames are not in a child forked after they started (fork
// copies only the calling thread): the child's renders must start threads of their own, not
// wait for the parent's workers. A child that hangs is stopped by its alarm.
TEST(Threads, AForkedChildRendersWithoutTheParentsWorkers) {
    auto vols = overlapping_three();
    RenderSettings st = settings(64, 48, 0.6);
    st.threads = 2;
    Image a = render_cpu(vols, looking_at_three(), st);  // the parent's workers are running now
    std::fflush(nullptr);
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
        alarm(20);
        Image b = render_cpu(vols, looking_at_three(), st);
        _exit(b.rgba == a.rgba ? 0 : 3);
    }
    int status = 0;
    ASSERT_EQ(waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status)) << "the child did not finish (signal " << (WIFSIGNALED(status) ? WTERMSIG(status) : 0) << ")";
    EXPECT_EQ(WEXITSTATUS(status), 0) << "the child's image differs";
}

// The renderer writes every pixel of its image without clearing it first: pixels no volume
// covers must still come out 0, also when the image's memory held something else before (a
// freed buffer of the same size, filled with NaN, which the allocator hands out again).
TEST(Image, PixelsOutsideTheVolumesAreZero) {
    auto g = float_grid(8, 8, 8, 1.0, [](int, int, int) { return 0.5f; });
    std::vector<RenderVolume> vols{volume(g, constant_tf(0.5, {1, 0, 0}))};
    RenderSettings st = settings(256, 256, 0.5);
    const Camera cam = parallel_camera({3.5, 3.5, 3.5}, {0, 0, 1}, {0, 1, 0}, 40.0);
    for (int round = 0; round < 3; ++round) {
        {
            std::vector<float, DefaultInitAllocator<float>> junk(size_t{256} * 256 * 4, NAN);
        }
        Image im = render_cpu(vols, cam, st);
        size_t covered = 0, nonzero_outside = 0;
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x) {
                const float* p = im.pixel(x, y);
                const bool in = std::abs(x - 127.5) < 14 && std::abs(y - 127.5) < 14;
                if (in) covered += p[3] > 0.1f;
                if (!in && !(p[0] == 0 && p[1] == 0 && p[2] == 0 && p[3] == 0)) ++nonzero_outside;
            }
        EXPECT_GT(covered, 300u);
        EXPECT_EQ(nonzero_outside, 0u) << "round " << round;
        EXPECT_EQ(count_non_finite(im), 0u);
    }
}

TEST(Stiff, OpaqueMediaAndHugeStepsStayDefined) {
    auto g = float_grid(16, 16, 16, 1.0, [](int i, int j, int k) {
        return ((i / 4 + j / 4 + k / 4) % 2) ? 1.0f : 0.0f;  // checkerboard
    });
    TransferFunction step;
    step.color = {{0, 0, 0, 1}, {0.5, 0, 0, 1}, {0.5, 1, 0, 0}, {1, 1, 0, 0}};
    step.opacity = {{0, 0}, {0.5, 0}, {0.5, 1}, {1, 1}};  // a step to fully opaque
    auto vols = std::vector<RenderVolume>{volume(g, step), volume(g, step, Mat4::translate({3, 3, 3}))};
    Camera cam = looking_at_three();
    cam.focal_point = {9, 9, 9};
    for (double ds : {1e-3, 0.3, 1e3}) {
        for (OverlapMode m : {OverlapMode::Sequential, OverlapMode::Weighted, OverlapMode::Extinction}) {
            RenderSettings st = settings(24, 24, ds);
            st.overlap = m;
            st.termination = 0.99;
            Image im = render_cpu(vols, cam, st);
            EXPECT_EQ(count_non_finite(im), 0u);
            EXPECT_EQ(count_outside(im, 0, 1), 0u);
        }
    }
}

TEST(Camera, InsideTheVolumeMatchesTheReference) {
    auto vols = overlapping_three();
    Camera cam;
    cam.position = {12, 12, 12};  // inside volume "a"
    cam.focal_point = {30, 20, 18};
    cam.view_up = {0, 0, 1};
    cam.view_angle = 60;
    RenderSettings st = settings(24, 24, 0.5);
    Image cpu = render_cpu(vols, cam, st);
    ImageError e = image_error(cpu, render_reference(vols, cam, st));
    EXPECT_EQ(count_non_finite(cpu), 0u);
    EXPECT_LT(e.rmse, 5e-3) << e.str();
    double sum = 0;
    for (float x : cpu.rgba) sum += x;
    EXPECT_GT(sum, 1.0) << "the camera inside the volume sees it";
}

TEST(Masks, OpacityFollowsTheInterpolatedMask) {
    // A constant CT with a mask that is 255 for i < 2 and 0 beyond: a ray along x through the
    // whole box accumulates only the masked part, with a linear fall-off over [1, 2].
    auto g = float_grid(16, 4, 4, 1.0, [](int, int, int) { return 0.5f; });
    const double a = 0.9;
    auto v = volume(g, constant_tf(a, {1, 1, 1}));
    auto mask = std::make_shared<std::vector<uint8_t>>(v.crop.voxel_count(), uint8_t{0});
    for (int k = 0; k < 4; ++k)
        for (int j = 0; j < 4; ++j)
            for (int i = 0; i < 2; ++i) (*mask)[(k * 4 + j) * 16 + i] = 255;
    v.mask = mask;
    Camera cam = parallel_camera({7.5, 1.5, 1.5}, {1, 0, 0}, {0, 0, 1}, 1);
    RenderSettings st = settings(3, 3, 0.05);
    Image im = render_cpu({v}, cam, st);
    // Mask fraction along x: 1 on [0, 1], 1 - s on [1, 2], 0 beyond; opacity a * m, so the
    // optical depth is -ln(1 - a) + integral_0^1 -ln(1 - a u) du
    //                = -ln(1 - a) + (1 - a) ln(1 - a) / a + 1.
    // (Nearest mask lookup would give 1.5 * -ln(1 - a): A differs by 0.016.)
    const double tau = -std::log(1 - a) + (1 - a) * std::log(1 - a) / a + 1;
    const double T = std::exp(-tau);
    EXPECT_NEAR(im.pixel(1, 1)[3], 1 - T, 2e-3);
    Image ref = render_reference({v}, cam, st);
    EXPECT_NEAR(ref.pixel(1, 1)[3], 1 - T, 5e-4);
}

// One check of the settings for every renderer: each bound fails with the caller's name and
// what is wrong; the defaults pass.
TEST(RenderSettings, ValidateNamesTheBadValue) {
    EXPECT_NO_THROW(RenderSettings{}.validate());
    auto fails = [](void (*edit)(RenderSettings&), const char* key) {
        RenderSettings st;
        edit(st);
        auto p = st.problem();
        ASSERT_TRUE(p.has_value()) << "accepted: " << key;
        EXPECT_EQ(p->key, key);
        try {
            st.validate("GL backend");
        } catch (const Error& e) {
            const std::string m = e.what();
            EXPECT_NE(m.find("GL backend: render setting "), std::string::npos) << m;
            EXPECT_NE(m.find(key), std::string::npos) << m;
            EXPECT_NE(m.find(", got "), std::string::npos) << "says the bad value: " << m;
            return;
        }
        ADD_FAILURE() << "validate() accepted: " << key;
    };
    fails([](RenderSettings& s) { s.width = 0; }, "size");
    fails([](RenderSettings& s) { s.height = 20000; }, "size");
    fails([](RenderSettings& s) { s.sample_distance = 0; }, "sample_distance");
    fails([](RenderSettings& s) { s.sample_distance = NAN; }, "sample_distance");
    fails([](RenderSettings& s) { s.sample_distance = INFINITY; }, "sample_distance");
    fails([](RenderSettings& s) { s.subspace_length = 0; }, "subspace_length");
    fails([](RenderSettings& s) { s.subspace_length = 4097; }, "subspace_length");
    fails([](RenderSettings& s) { s.lut_size = 1; }, "lut_size");
    fails([](RenderSettings& s) { s.preintegration_size = 1; }, "preintegration_size");
    fails([](RenderSettings& s) { s.preintegration_size = 4097; }, "preintegration_size");
    fails([](RenderSettings& s) { s.termination = 1.5; }, "termination");
    fails([](RenderSettings& s) { s.termination = 0; }, "termination");
    fails([](RenderSettings& s) { s.tolerance = -1; }, "tolerance");
    fails([](RenderSettings& s) { s.tolerance = 1; }, "tolerance");
    fails([](RenderSettings& s) { s.threads = -2; }, "threads");
    fails([](RenderSettings& s) { s.threads = 5000; }, "threads");
}

// The scene config and the command line give some settings; the rest keep RenderSettings'
// defaults (their one home), and the later input wins.
TEST(RenderSettings, InputResolvesOverTheDefaults) {
    RenderSettingsInput none;
    const RenderSettings d;
    RenderSettings r = none.resolve();
    EXPECT_EQ(r.width, d.width);
    EXPECT_EQ(r.sample_distance, d.sample_distance);
    EXPECT_EQ(r.lut_size, d.lut_size);
    EXPECT_EQ(none.resolve(0.25).sample_distance, 0.25) << "a scene's default step";

    RenderSettingsInput config, cli;
    config.sample_distance = 2.0;
    config.lut_size = 64;
    config.integrator = Integrator::Preintegrated;
    cli.sample_distance = 0.5;
    cli.threads = 1;
    config.merge(cli);
    r = config.resolve(0.25);
    EXPECT_EQ(r.sample_distance, 0.5) << "the command line wins, and a given step beats the scene's";
    EXPECT_EQ(r.lut_size, 64);
    EXPECT_EQ(r.threads, 1);
    EXPECT_EQ(r.integrator, Integrator::Preintegrated);
    EXPECT_EQ(r.preintegration_size, d.preintegration_size);

    RenderSettingsInput bad;
    bad.lut_size = 1;
    ASSERT_TRUE(bad.problem().has_value());
    EXPECT_EQ(bad.problem()->key, "lut_size");
    EXPECT_THROW(bad.resolve(), Error);
}
