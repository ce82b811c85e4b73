// The fast paths change the work, never the picture: the vector path against the scalar
// path, empty-space skipping against none, and skipping that follows transfer-function edits.
#include <gtest/gtest.h>

#include <cstdio>

#include "plugin/core/kernel.h"
#include "plugin/core/raycaster.h"
#include "ui/scene/builders.h"
#include "ui/scene/scene.h"

using namespace mvr;

namespace {

Scene phantom_scene(int px) {
    SceneDesc d = default_scene();
    d.data.phantom.size = 64;
    d.render.width = d.render.height = px;
    return build_scene(d);
}

// The bench's view of its cubes (ui/bench/bench.cpp: the same camera since before issue 23
// gave azimuth and elevation VTK's signs), square.
Camera bench_view(const std::vector<RenderVolume>& volumes) {
    CameraDesc cd;
    cd.azimuth = -30;
    cd.elevation = -20;
    return scene_camera(cd, volumes, 1.0);
}

struct Restore {
    ~Restore() {
        kernel::set_simd_enabled(true);
        kernel::set_skipping_enabled(true);
    }
};

}  // namespace

TEST(Paths, VectorPathMatchesScalarPath) {
    Restore restore;
    Scene s = phantom_scene(64);
    for (OverlapMode m : {OverlapMode::Sequential, OverlapMode::Weighted, OverlapMode::Extinction}) {
        RenderSettings st = s.plan.settings;
        st.overlap = m;
        kernel::set_simd_enabled(true);
        RenderStats vs;
        Image v = render_cpu(s.plan.volumes, s.camera, st, &vs);
        kernel::set_simd_enabled(false);
        RenderStats ss;
        Image sc = render_cpu(s.plan.volumes, s.camera, st, &ss);
        EXPECT_EQ(ss.simd, "scalar");
        // Same samples and classification; the vector path composites by a scan (products
        // in another order) and uses Highway's log1p/expm1: 2e-4 (measured ~2e-5).
        ImageError e = image_error(v, sc);
        EXPECT_LE(e.max_abs, 2e-4) << overlap_name(m) << " " << e.str();
    }
}

TEST(Paths, PreintegratedVectorPathMatchesScalarPath) {
    // Pre-integrated volumes have their own vector classification (segment ends shared
    // between lanes, optical depth from the prefix integral, colour from the 2D table); the
    // scalar path computes the same segments one at a time, in double.
    Restore restore;
    Scene s = phantom_scene(64);
    for (OverlapMode m : {OverlapMode::Sequential, OverlapMode::Extinction}) {
        RenderSettings st = s.plan.settings;
        st.overlap = m;
        st.integrator = Integrator::Preintegrated;
        kernel::set_simd_enabled(true);
        RenderStats vs;
        Image v = render_cpu(s.plan.volumes, s.camera, st, &vs);
        EXPECT_NE(vs.simd, "scalar");
        kernel::set_simd_enabled(false);
        Image sc = render_cpu(s.plan.volumes, s.camera, st);
        // Float against double optical depths of nearly opaque segments: a few pixels differ
        // by up to ~2.5e-4 (measured), the image as a whole by ~5e-6 rms.
        ImageError e = image_error(v, sc);
        EXPECT_LE(e.max_abs, 5e-4) << overlap_name(m) << " " << e.str();
        EXPECT_LE(e.rmse, 2e-5) << overlap_name(m) << " " << e.str();
        // And pre-integration does change the picture (a little: the phantom's TFs are smooth).
        st.integrator = Integrator::Exponential;
        kernel::set_simd_enabled(true);
        Image ex = render_cpu(s.plan.volumes, s.camera, st);
        EXPECT_GT(image_error(v, ex).max_abs, 1e-4);
    }
}

TEST(Paths, SkippingDoesNotChangeThePictureAndSavesSamples) {
    Restore restore;
    Scene s = phantom_scene(64);
    kernel::set_skipping_enabled(false);
    RenderStats full;
    Image a = render_cpu(s.plan.volumes, s.camera, s.plan.settings, &full);
    kernel::set_skipping_enabled(true);
    RenderStats skip;
    Image b = render_cpu(s.plan.volumes, s.camera, s.plan.settings, &skip);
    ImageError e = image_error(a, b);
    // Skipped samples have no opacity. What remains is rounding: where another volume's part
    // of a stretch is empty, the smart selector composites directly instead of through the
    // sample array (measured max 8e-5): 2e-4.
    EXPECT_LE(e.max_abs, 2e-4) << e.str();
    EXPECT_LT(static_cast<double>(skip.samples), 0.8 * static_cast<double>(full.samples));
}

TEST(Paths, PacketsOfOneVolumeSkipItsEmptyBricks) {
    // One tissue alone: its rays are one-volume packet lanes whose stretches leave the empty
    // bricks out (a lane through several stretches of one volume, not its whole interval).
    Restore restore;
    Scene s = phantom_scene(64);
    for (const RenderVolume& v : s.plan.volumes) {
        SCOPED_TRACE(v.name);
        const std::vector<RenderVolume> one = {v};
        kernel::set_skipping_enabled(false);
        RenderStats full;
        Image a = render_cpu(one, s.camera, s.plan.settings, &full);
        kernel::set_skipping_enabled(true);
        RenderStats skip;
        Image b = render_cpu(one, s.camera, s.plan.settings, &skip);
        EXPECT_LE(image_error(a, b).max_abs, 2e-4);
        EXPECT_GT(skip.packet_rays, skip.rays / 2);
        // No sample in a skipped brick nor past the termination (sampling a lane's whole
        // interval took 1.03x-1.14x the samples needed here), and fewer than without skipping
        // (0.52x-0.85x).
        EXPECT_LE(skip.samples, skip.samples_needed);
        EXPECT_LT(static_cast<double>(skip.samples), 0.9 * static_cast<double>(full.samples));
    }
}

TEST(Paths, SkippingFollowsTransferFunctionEdits) {
    Restore restore;
    Scene s = phantom_scene(48);
    // Bone only where its TF is opaque: raise the threshold, then lower it again.
    std::vector<RenderVolume> vols;
    for (const auto& v : s.plan.volumes)
        if (v.name == "bone") vols.push_back(v);
    ASSERT_EQ(vols.size(), 1u);
    TransferFunction high = vols[0].tf, low = vols[0].tf;
    high.opacity = {{1100, 0}, {1200, 0.5}};
    low.opacity = {{-1000, 0.02}, {0, 0.02}};
    uint64_t samples[2];
    int i = 0;
    for (const TransferFunction* tf : {&high, &low}) {
        vols[0].tf = *tf;
        kernel::set_skipping_enabled(true);
        RenderStats st;
        Image with = render_cpu(vols, s.camera, s.plan.settings, &st);
        kernel::set_skipping_enabled(false);
        Image without = render_cpu(vols, s.camera, s.plan.settings);
        EXPECT_LE(image_error(with, without).max_abs, 2e-4);
        samples[i++] = st.samples;
    }
    // The high threshold leaves most bricks empty; the low one makes them all visible.
    EXPECT_LT(samples[0], samples[1]);
}

namespace {

// Two cubes of `type` voxels (a ramp, steepest along x, then y, then z, so that a mix-up of
// the axes shows; NaN holes in the float one) overlapping by half, with a third far off: rays
// through one volume, through the overlap, and across a gap.
std::vector<RenderVolume> cubes_scene(ScalarType type) {
    auto g = std::make_shared<Grid>();
    const int n = 24;
    g->dims = {n, n, n};
    g->type = type;
    g->allocate();
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                const double s = (4.0 * i + 2.0 * j + k) / (7.0 * (n - 1));  // every axis differs
                if (type == ScalarType::Float32)
                    g->as<float>()[g->index(i, j, k)] = (i + j + k) % 11 == 0 ? NAN : static_cast<float>(s);
                else
                    g->as<uint8_t>()[g->index(i, j, k)] = static_cast<uint8_t>(std::lround(255 * s));
            }
    if (type == ScalarType::UInt8) g->rescale_slope = 1.0 / 255.0;
    std::vector<RenderVolume> out;
    const double offs[3] = {0, 0.5 * n, 3.0 * n};
    const double cols[3][3] = {{0.9, 0.2, 0.2}, {0.2, 0.9, 0.3}, {0.2, 0.4, 0.9}};
    for (int c = 0; c < 3; ++c) {
        RenderVolume v;
        v.name = "cube" + std::to_string(c);
        v.grid = g;
        v.crop = IndexBox::whole(*g);
        v.tf.color = {{0, cols[c][0], cols[c][1], cols[c][2]}, {1, cols[c][0], cols[c][1], cols[c][2]}};
        v.tf.opacity = {{0, 0.0}, {1, 0.3}};
        v.transform = Mat4::translate({offs[c], offs[c], offs[c]});
        out.push_back(v);
    }
    return out;
}

Camera cubes_camera() {
    Camera c;
    c.focal_point = {40, 40, 40};
    c.position = {160, -60, 110};
    c.view_up = {0, 0, 1};
    c.view_angle = 40;
    return c;
}

// The scenes the packet tests render: 8-bit cubes, float cubes with NaN holes (both
// overlapping, 64x64, half-voxel steps) and the phantom (masked 16-bit volumes with
// empty-space skipping).
struct Case {
    std::string name;
    std::vector<RenderVolume> volumes;
    Camera camera;
    RenderSettings settings;
};

std::vector<Case> path_cases() {
    const Scene ph = phantom_scene(64);
    RenderSettings cst;
    cst.width = cst.height = 64;
    cst.sample_distance = 0.5;
    return {{"uint8 cubes", cubes_scene(ScalarType::UInt8), cubes_camera(), cst},
            {"float cubes", cubes_scene(ScalarType::Float32), cubes_camera(), cst},
            {"phantom", ph.plan.volumes, ph.camera, ph.plan.settings}};
}

}  // namespace

TEST(Paths, PacketsMatchThePerRayPath) {
    // The packet path (a ray per vector lane, co-located samples combined in the lane) against
    // the per-ray path (subspaces and their sample array), in every overlap mode: on cubes
    // that overlap (8-bit, and float with NaN holes) and on the phantom (masked 16-bit
    // volumes with empty-space skipping). Same samples and rules; only the order of float
    // sums differs.
    Restore restore;
    const std::vector<Case> cases = path_cases();
    for (const Case& c : cases)
        for (OverlapMode m : {OverlapMode::Sequential, OverlapMode::Weighted, OverlapMode::Extinction}) {
            const std::string what = c.name + ", " + overlap_name(m);
            RenderSettings st = c.settings;
            st.overlap = m;
            st.sample_array = false;
            RenderStats ps;
            Image p = render_cpu(c.volumes, c.camera, st, &ps);
            st.sample_array = true;
            RenderStats rs;
            Image r = render_cpu(c.volumes, c.camera, st, &rs);
            EXPECT_GT(ps.packet_rays, ps.rays / 2) << what;
            EXPECT_EQ(rs.packet_rays, 0u) << what;
            EXPECT_EQ(ps.rays, rs.rays) << what;
            EXPECT_GT(ps.packet_overlap_steps, 0u) << what << ": volumes meet on some rays";
            // A lane takes no sample past its ray's termination, nor in skipped bricks.
            EXPECT_LE(ps.samples, ps.samples_needed) << what;
            EXPECT_GT(ps.terminated, 0u) << what;
            EXPECT_EQ(ps.terminated, rs.terminated) << what;
            ImageError e = image_error(p, r);
            EXPECT_LE(e.max_abs, 2e-4) << what << " " << e.str();
            EXPECT_GT(image_error(p, Image(p.width, p.height)).max_abs, 0.2) << what << ": something is drawn";
        }
}

TEST(Paths, EveryInstructionSetGivesTheScalarPathsPicture) {
    // Each target of the vector path has code of its own (AVX2 reads voxels and table entries
    // with scalar loads where the others gather; lanes per packet differ): every target this
    // machine can run, on 8-bit, float (with NaN holes) and masked 16-bit volumes, through the
    // packets and the per-ray path, against the scalar path.
    Restore restore;
    struct TargetReset {
        ~TargetReset() { kernel::use_simd_target(""); }
    } reset;
    const std::vector<Case> cases = path_cases();
    const std::vector<std::string> targets = kernel::simd_targets();
    ASSERT_FALSE(targets.empty());
    EXPECT_FALSE(kernel::use_simd_target("no such target"));
    std::string seen;
    for (const Case& c : cases) {
        kernel::set_simd_enabled(false);
        const Image sc = render_cpu(c.volumes, c.camera, c.settings);
        kernel::set_simd_enabled(true);
        ASSERT_GT(image_error(sc, Image(sc.width, sc.height)).max_abs, 0.2) << c.name << ": something is drawn";
        for (const std::string& t : targets) {
            ASSERT_TRUE(kernel::use_simd_target(t)) << t;
            for (bool array : {false, true}) {
                RenderSettings st = c.settings;
                st.sample_array = array;
                RenderStats s;
                const Image v = render_cpu(c.volumes, c.camera, st, &s);
                const std::string what = c.name + ", " + t + (array ? ", per ray" : ", packets");
                EXPECT_EQ(s.simd, t) << what;
                // (Packets need 4 lanes: the one-lane SCALAR target traces ray by ray.)
                if (!array && kernel::packet_lanes() >= 4) {
                    EXPECT_GT(s.packet_rays, s.rays / 2) << what;
                }
                const ImageError e = image_error(v, sc);
                EXPECT_LE(e.max_abs, 2e-4) << what << " " << e.str();
            }
            if (c.name == "phantom") seen += t + " ";
        }
    }
    std::printf("vector path checked on: %s\n", seen.c_str());
}

TEST(Paths, QueuedRaysKeepTheLanesBusy) {
    // The bench's three cubes 8 apart: small on screen, rays of 15 samples on average (the
    // ramp is opaque), each meeting one cube. Their tiles' rays go to queues whose idle lanes
    // take the next rays; packets of a ray per lane used 0.74 of the lanes on AVX-512 (0.79 on
    // AVX2, 0.84 on SSE4), the queues 0.90 (0.89, 0.92). Every target, against the per-ray path.
    Restore restore;
    struct TargetReset {
        ~TargetReset() { kernel::use_simd_target(""); }
    } reset;
    CubesDesc d;
    d.count = 3;
    d.gap = 8;
    CubesScene cs = make_cubes(d);
    const Camera cam = bench_view(cs.volumes);
    RenderSettings st;
    st.width = st.height = 512;
    st.sample_array = true;
    RenderStats rs;
    const Image per_ray = render_cpu(cs.volumes, cam, st, &rs);
    ASSERT_GT(rs.rays, 1000u);
    st.sample_array = false;
    for (const std::string& t : kernel::simd_targets()) {
        ASSERT_TRUE(kernel::use_simd_target(t)) << t;
        if (kernel::packet_lanes() < 4) continue;  // (no packets: ray by ray)
        RenderStats s;
        const Image q = render_cpu(cs.volumes, cam, st, &s);
        EXPECT_EQ(s.rays, rs.rays) << t;
        EXPECT_GT(s.queue_rays, s.rays * 9 / 10) << t;
        EXPECT_GT(s.queue_refills, 0u) << t;
        EXPECT_LE(s.samples, s.samples_needed) << t;
        EXPECT_EQ(s.terminated, rs.terminated) << t;
        const double use = static_cast<double>(s.packet_samples) / static_cast<double>(s.packet_lane_slots);
        EXPECT_GT(use, kernel::packet_lanes() == 4 ? 0.88 : 0.85) << t;
        const ImageError e = image_error(q, per_ray);
        EXPECT_LE(e.max_abs, 2e-4) << t << " " << e.str();
        std::printf("%s: %d lanes, %.3f of them used, %llu rays queued, %llu refills\n", t.c_str(),
                    kernel::packet_lanes(), use, static_cast<unsigned long long>(s.queue_rays),
                    static_cast<unsigned long long>(s.queue_refills));
    }
    EXPECT_GT(image_error(per_ray, Image(per_ray.width, per_ray.height)).max_abs, 0.2) << "something is drawn";
}

TEST(Paths, PacketsHonourTheDepthLimit) {
    // Opaque geometry in front (a per-pixel t_max) cuts every lane's ray where it cuts the
    // per-ray path's.
    Restore restore;
    auto vols = cubes_scene(ScalarType::UInt8);
    RenderSettings st;
    st.width = st.height = 48;
    std::vector<float> tmax(static_cast<size_t>(st.width) * st.height);
    for (size_t i = 0; i < tmax.size(); ++i) tmax[i] = (i % 7 < 3) ? 150.0f : INFINITY;
    DepthLimit d{tmax.data()};
    st.sample_array = false;
    Image p = render_cpu(vols, cubes_camera(), st, nullptr, d);
    st.sample_array = true;
    Image r = render_cpu(vols, cubes_camera(), st, nullptr, d);
    EXPECT_LE(image_error(p, r).max_abs, 2e-4);
    Image full = render_cpu(vols, cubes_camera(), st);
    EXPECT_GT(image_error(p, full).max_abs, 0.05);  // the limit does cut
}

// The packets' slab tests (box_rays_simd, a vector of rays at a time) give every ray the
// interval the per-ray slab test gives it: generic rays of a perspective and a parallel
// camera, rays exactly parallel to faces (inside the slab, on a face, just outside), rays
// that miss, and depth limits in front of, inside and behind the box.
TEST(Paths, BoxRaysMatchThePerRaySlabTest) {
    kernel::VolumeSetup v;
    kernel::VolumeRays r;
    const double lo[3] = {-0.5, -0.5, -0.5}, hi[3] = {39.5, 19.5, 9.5};
    for (int a = 0; a < 3; ++a) v.lo[a] = lo[a], v.hi[a] = hi[a];
    auto segment = [](int64_t k, double ds, double t0, double t1) {
        return std::max(0.0, std::min(t1, (k + 0.5) * ds) - std::max(t0, (k - 0.5) * ds));
    };
    int checked = 0, hits = 0;
    for (int camera = 0; camera < 3; ++camera) {
        kernel::RayBlock b;
        b.ds = camera == 2 ? 0.37 : 1.0;
        if (camera == 0) {  // perspective: one origin, directions over the block
            b.perspective = true;
            b.rr = 0.3, b.uu = 0.2;
            r.o0 = {-30, 5, 3}, r.oR = {0, 0, 0}, r.oU = {0, 0, 0};
            r.dF = {0.9, 0.1, 0.05}, r.dR = {0.1, 0.5, 0.0}, r.dU = {0.0, 0.1, 0.4};
        } else {  // parallel along x exactly: d_y = d_z = 0, origins across the faces
            b.perspective = false;
            r.o0 = {-30, 9.5, 4.5}, r.oR = {0, 10.0, 0}, r.oU = {0, 0, 5.0};
            r.dF = {1, 0, 0}, r.dR = {0, 0, 0}, r.dU = {0, 0, 0};
        }
        b.n = kernel::kMaxPacket;
        for (int l = 0; l < b.n; ++l) {
            // nx, ny over [-1.2, 1.2], with the exact face positions of the parallel camera
            // (o_y = 9.5 + 10 nx: -0.5 and 19.5 at nx = -1 and 1; o_z: -0.5, 9.5 at ny = -1, 1).
            const double grid[4] = {-1.0, -0.37, 1.0, 1.2};
            b.nx[l] = grid[l % 4];
            b.ny[l] = grid[(l / 4 + camera) % 4] * (l % 3 == 0 ? -1 : 1);
            b.t_max[l] = l % 5 == 0 ? 35.0 : l % 7 == 0 ? 10.0 : INFINITY;
        }
        kernel::BoxRays out;
        kernel::box_rays_simd(v, r, b, out);
        for (int l = 0; l < b.n; ++l) {
            Vec3 o = r.o0 + r.oR * b.nx[l] + r.oU * b.ny[l];
            Vec3 d = r.dF + r.dR * b.nx[l] + r.dU * b.ny[l];
            if (b.perspective) d = d / std::sqrt(1.0 + b.nx[l] * b.nx[l] * b.rr + b.ny[l] * b.ny[l] * b.uu);
            RayInterval iv = intersect_index_space(o, d, lo, hi, b.ds, 0.0, b.t_max[l]);
            SCOPED_TRACE("camera " + std::to_string(camera) + " lane " + std::to_string(l));
            ++checked;
            ASSERT_EQ(out.ke[l] < out.kb[l], iv.empty());
            if (iv.empty()) continue;
            ++hits;
            EXPECT_EQ(static_cast<int64_t>(out.kb[l]), iv.k_begin);
            EXPECT_EQ(static_cast<int64_t>(out.ke[l]), iv.k_end);
            EXPECT_NEAR(out.t_in[l], iv.t_in, 1e-9 * (1 + std::abs(iv.t_in)));
            EXPECT_NEAR(out.t_out[l], iv.t_out, 1e-9 * (1 + std::abs(iv.t_out)));
            EXPECT_NEAR(out.len_b[l], segment(iv.k_begin, b.ds, iv.t_in, iv.t_out), 1e-9);
            EXPECT_NEAR(out.len_e[l], segment(iv.k_end, b.ds, iv.t_in, iv.t_out), 1e-9);
            Vec3 p0 = o + d * (static_cast<double>(iv.k_begin) * b.ds);
            EXPECT_NEAR(out.p0[0][l], p0.x, 1e-9 * (1 + std::abs(p0.x)));
            EXPECT_NEAR(out.p0[1][l], p0.y, 1e-9 * (1 + std::abs(p0.y)));
            EXPECT_NEAR(out.p0[2][l], p0.z, 1e-9 * (1 + std::abs(p0.z)));
            for (double t : {out.t_in[l], out.t_out[l], out.len_b[l], out.len_e[l]}) EXPECT_TRUE(std::isfinite(t));
        }
    }
    EXPECT_EQ(checked, 3 * kernel::kMaxPacket);
    EXPECT_GT(hits, 12);              // most rays meet the box ...
    EXPECT_LT(hits, checked);         // ... and some miss it
}

TEST(Paths, NearestRunsOnTheVectorPathWithTheScalarPathsPicture) {
    // Nearest interpolation (one gathered voxel per sample) runs on the vector path, in packets
    // and per ray, and gives the scalar path's picture (the same rounding to the nearest
    // voxel): 8-bit and float cubes (NaN holes), and the phantom (masked 16-bit volumes).
    Restore restore;
    Scene ph = phantom_scene(64);
    RenderSettings cst;
    cst.width = cst.height = 64;
    cst.sample_distance = 0.5;
    struct Case {
        std::string name;
        std::vector<RenderVolume> volumes;
        Camera camera;
        RenderSettings settings;
    };
    std::vector<Case> cases = {{"uint8 cubes", cubes_scene(ScalarType::UInt8), cubes_camera(), cst},
                               {"float cubes", cubes_scene(ScalarType::Float32), cubes_camera(), cst},
                               {"phantom", ph.plan.volumes, ph.camera, ph.plan.settings}};
    for (Case& c : cases) {
        std::vector<RenderVolume> linear_volumes = c.volumes;
        for (auto& v : c.volumes) v.interpolation = Interpolation::Nearest;
        for (OverlapMode m : {OverlapMode::Sequential, OverlapMode::Extinction}) {
            const std::string what = c.name + ", " + overlap_name(m);
            RenderSettings st = c.settings;
            st.overlap = m;
            kernel::set_simd_enabled(true);
            const Image linear = render_cpu(linear_volumes, c.camera, st);
            st.sample_array = false;
            RenderStats ps, rs, ss;
            const Image p = render_cpu(c.volumes, c.camera, st, &ps);
            st.sample_array = true;
            const Image r = render_cpu(c.volumes, c.camera, st, &rs);
            kernel::set_simd_enabled(false);
            const Image sc = render_cpu(c.volumes, c.camera, st, &ss);
            EXPECT_NE(ps.simd, "scalar") << what;
            EXPECT_GT(ps.packet_rays, ps.rays / 2) << what;
            EXPECT_EQ(rs.packet_rays, 0u) << what;
            EXPECT_EQ(ss.simd, "scalar") << what;
            EXPECT_LE(image_error(p, sc).max_abs, 2e-4) << what << " packets " << image_error(p, sc).str();
            EXPECT_LE(image_error(r, sc).max_abs, 2e-4) << what << " per ray " << image_error(r, sc).str();
            // Nearest, not linear, sampling ran.
            EXPECT_GT(image_error(p, linear).max_abs, 0.003) << what;
        }
    }
}

TEST(Paths, FrameBufferGivesEachFramesOwnPicture) {
    // A frame into a kept image clears only the tiles drawn before that nothing reaches now:
    // every frame of a moving, zooming camera, a frame with nothing to draw and a frame of
    // another size must equal a render into a fresh image, pixel for pixel.
    CubesDesc d;
    d.count = 2;
    d.size = 24;
    d.gap = 1.0;
    CubesScene cs = make_cubes(d);
    RenderSettings st;
    st.width = st.height = 96;
    FrameBuffer fb;
    struct Step {
        double azimuth, zoom;
        int size;
        bool empty;
    };
    const Step steps[] = {{0, 1.0, 96, false}, {40, 2.5, 96, false}, {80, 0.6, 96, false},
                          {80, 0.6, 96, true},  {10, 1.8, 96, false}, {10, 1.8, 64, false},
                          {-60, 1.0, 64, false}};
    size_t dark_frames = 0;
    for (const Step& s : steps) {
        CameraDesc cd;
        cd.azimuth = s.azimuth;
        cd.elevation = 15;
        cd.zoom = s.zoom;
        st.width = st.height = s.size;
        std::vector<RenderVolume> vols = cs.volumes;
        if (s.empty)  // every volume out of the picture: no tile is traced
            for (auto& v : vols) v.crop = IndexBox{};
        Camera cam = scene_camera(cd, cs.volumes, 1.0);
        const Image& kept = render_cpu(fb, vols, cam, st);
        Image fresh = render_cpu(vols, cam, st);
        ASSERT_EQ(kept.width, fresh.width);
        ASSERT_EQ(kept.height, fresh.height);
        EXPECT_EQ(image_error(kept, fresh).max_abs, 0.0) << "azimuth " << s.azimuth << " zoom " << s.zoom;
        size_t lit = 0;
        for (size_t i = 3; i < fresh.rgba.size(); i += 4) lit += fresh.rgba[i] > 0;
        if (s.empty) EXPECT_EQ(lit, 0u);
        else EXPECT_GT(lit, 0u);
        dark_frames += lit == 0;
    }
    EXPECT_EQ(dark_frames, 1u);  // only the empty one
    Image taken = fb.take();
    EXPECT_EQ(taken.width, 64);
    EXPECT_TRUE(fb.image().rgba.empty());
}

TEST(Paths, FrameBufferKeepsNothingOfTheLastFramesSettings) {
    // The kept image also keeps the threads' tracers between frames: a frame after one with
    // other volumes, another K, termination, overlap mode, path or thread count must give the
    // pixels and the counts of a render with fresh tracers.
    CubesDesc d;
    d.count = 3;
    d.size = 64;  // rays longer than K = 100 samples
    d.gap = -0.3;
    CubesScene cs = make_cubes(d);
    FrameBuffer fb;
    struct Step {
        int volumes, k, threads;
        double termination;
        OverlapMode overlap;
        bool sample_array;
    };
    const Step steps[] = {{3, 40, 2, 0.99, OverlapMode::Extinction, false},
                          {1, 40, 2, 0.99, OverlapMode::Extinction, false},
                          {3, 7, 1, 0.5, OverlapMode::Sequential, true},
                          {2, 100, 3, 1.0, OverlapMode::Weighted, true},
                          {2, 100, 3, 1.0, OverlapMode::Weighted, false},
                          {3, 12, 2, 0.9, OverlapMode::Extinction, true},
                          {3, 40, 2, 0.99, OverlapMode::Extinction, false}};
    const Camera cam = bench_view(cs.volumes);
    for (const Step& s : steps) {
        RenderSettings st;
        st.width = st.height = 80;
        st.subspace_length = s.k;
        st.threads = s.threads;
        st.termination = s.termination;
        st.overlap = s.overlap;
        st.sample_array = s.sample_array;
        std::vector<RenderVolume> vols(cs.volumes.begin(), cs.volumes.begin() + s.volumes);
        RenderStats ks, fs;
        const Image& kept = render_cpu(fb, vols, cam, st, &ks);
        const Image fresh = render_cpu(vols, cam, st, &fs);
        const std::string what = "volumes " + std::to_string(s.volumes) + " K " + std::to_string(s.k);
        EXPECT_EQ(image_error(kept, fresh).max_abs, 0.0) << what;
        EXPECT_GT(fs.samples, 0u) << what;
        EXPECT_EQ(ks.samples, fs.samples) << what;
        EXPECT_EQ(ks.rays, fs.rays) << what;
        EXPECT_EQ(ks.samples_needed, fs.samples_needed) << what;
        EXPECT_EQ(ks.packet_rays, fs.packet_rays) << what;
        EXPECT_EQ(ks.subspaces, fs.subspaces) << what;
    }
}

TEST(Paths, FrameBufferFollowsEditsOfTheVolumes) {
    // A viewer's frames keep the set-up of each volume that did not change (its tables,
    // bricks, index box): every edit between two frames -- of a transfer function, a
    // transform, a crop box, a mask, the interpolation, the voxels, the sample distance, the
    // table size, the integrator, the volumes' order -- must show in the next frame as in a
    // render from scratch.
    Restore restore;
    CubesDesc d;
    d.count = 3;
    d.size = 32;
    d.gap = -0.2;
    CubesScene cs = make_cubes(d);
    const Camera cam = bench_view(cs.volumes);
    RenderSettings st;
    st.width = st.height = 64;
    std::vector<RenderVolume> vols = cs.volumes;
    FrameBuffer fb;
    Image before;
    int changed = 0;
    auto frame = [&](const std::string& what, bool shows = true) {
        const Image& kept = render_cpu(fb, vols, cam, st);
        const Image fresh = render_cpu(vols, cam, st);
        EXPECT_EQ(image_error(kept, fresh).max_abs, 0.0) << what;
        if (!before.rgba.empty() && image_error(fresh, before).max_abs > 1e-3) ++changed;
        else if (!before.rgba.empty() && shows) ADD_FAILURE() << what << ": the edit does not change the picture";
        before = fresh;
    };
    frame("first");
    vols[1].tf.opacity = {{0.0, 0.0}, {0.5, 0.9}, {1.0, 0.2}};
    frame("opacity edit");
    vols[1].tf.color = {{0.0, 0.1, 0.9, 0.2}, {1.0, 0.9, 0.1, 0.1}};
    frame("colour edit");
    vols[0].tf.unit_distance = 5.0;
    frame("unit distance");
    vols[2].transform = Mat4::translate({3.0, 2.0, -4.0}) * vols[2].transform;
    frame("transform");
    vols[0].crop.hi[2] -= 12;
    frame("crop box");
    auto mask = std::make_shared<std::vector<uint8_t>>(vols[1].crop.voxel_count(), uint8_t{255});
    for (size_t i = 0; i < mask->size(); i += 3) (*mask)[i] = 0;
    vols[1].mask = mask;
    frame("mask");
    vols[2].interpolation = Interpolation::Nearest;
    frame("nearest");
    auto grid = std::make_shared<Grid>(*vols[2].grid);
    auto data = std::make_shared<std::vector<uint8_t>>(*grid->data);
    for (size_t i = 0; i < data->size(); i += 2) (*data)[i] = static_cast<uint8_t>(255 - (*data)[i]);
    grid->data = data;
    vols[2].grid = grid;
    frame("other voxels");
    st.sample_distance = 0.7;
    frame("sample distance");
    st.lut_size = 16;
    frame("table size");
    st.integrator = Integrator::Preintegrated;
    frame("pre-integration");
    st.integrator = Integrator::Exponential;
    frame("exponential");
    // The same volumes in another order: each place's set-up is of another volume now (the
    // picture changes little: the combined samples of overlaps do not depend on the order).
    std::swap(vols[0], vols[1]);
    frame("order", false);
    EXPECT_GE(changed, 12);
}

TEST(Paths, VolumesBehindTheCameraCostNoRays) {
    // A camera turned away from every volume traces no pixel (each box lies wholly behind it);
    // one inside a volume still sees it (a corner behind: the whole picture is tested).
    CubesDesc d;
    d.count = 2;
    d.size = 24;
    CubesScene cs = make_cubes(d);
    RenderSettings st;
    st.width = st.height = 64;
    Camera away = scene_camera(CameraDesc{}, cs.volumes, 1.0);
    away.focal_point = away.position + (away.position - away.focal_point);
    RenderStats s;
    Image im = render_cpu(cs.volumes, away, st, &s);
    EXPECT_EQ(s.pixels_traced, 0u);
    EXPECT_EQ(count_outside(im, 0.0f, 0.0f), 0u);
    Camera inside = away;
    inside.position = {11.5, 11.5, 11.5};
    inside.focal_point = {11.5, 30.0, 11.5};
    Image in = render_cpu(cs.volumes, inside, st, &s);
    EXPECT_EQ(s.pixels_traced, static_cast<uint64_t>(st.width) * st.height);
    EXPECT_GT(count_outside(in, 0.0f, 0.0f), 0u);
    EXPECT_EQ(count_non_finite(in), 0u);
}
