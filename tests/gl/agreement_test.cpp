// GL backend vs CPU backend: the same scenes give the same premultiplied linear RGBA, read
// back from a float render target (no 8-bit framebuffer in the way), within tolerances set a
// little above what was measured on Mesa llvmpipe. Where the two differ, it is float
// arithmetic (ray set-up and slab test in float instead of double, GLSL's exp/log), the
// texture unit's filtering (CT and masks interpolated by the sampler, not by the CPU's
// float lerps) and, through those, an occasional table entry one off. See
// docs/gl_backend.md for the numbers.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "plugin/core/raycaster.h"
#include "tests/gl/gl_testing.h"
#include "ui/scene/builders.h"
#include "ui/scene/stability.h"

using namespace mvr;
using namespace mvr::gltest;

namespace {

struct Tolerance {
    double rmse, max_abs;
};

void expect_close(const Image& gl, const Image& cpu, Tolerance tol, const std::string& what) {
    ASSERT_EQ(gl.width, cpu.width);
    ASSERT_EQ(gl.height, cpu.height);
    EXPECT_EQ(count_non_finite(gl), 0u) << what;
    EXPECT_EQ(count_outside(gl, 0.0f, 1.0f), 0u) << what;
    ImageError e = image_error(gl, cpu);
    std::printf("[ measured ] %-40s GL vs CPU: rmse %.3g, max abs %.3g\n", what.c_str(), e.rmse,
                e.max_abs);
    EXPECT_LE(e.rmse, tol.rmse) << what << ": " << e.str() << "; " << worst_pixel(gl, cpu);
    EXPECT_LE(e.max_abs, tol.max_abs) << what << ": " << e.str() << "; " << worst_pixel(gl, cpu);
}

struct ConfigCase {
    const char* config;
    Tolerance tol;
};

// Measured on llvmpipe (Mesa 22.3, Debian 12) at these sizes (rmse, max abs): default
// 8.3e-5 / 5.6e-3, exploded 1.0e-4 / 6.9e-3, overlapped 9.7e-5 / 5.6e-3 (8-bit masks, see
// below), two_cubes 9e-7 / 7.7e-5, three_cubes 1.4e-6 / 1.8e-4, two_cubes_overlap
// 2.5e-6 / 2.1e-4, real_mr_kmeans 9.1e-5 / 1.3e-3 (8-bit masks). Tolerances: about 1.5x.
const ConfigCase kConfigs[] = {
    {"default", {1.5e-4, 1e-2}},        {"exploded", {1.5e-4, 1e-2}},
    {"overlapped", {1.5e-4, 1e-2}},     {"two_cubes", {5e-6, 3e-4}},
    {"three_cubes", {5e-6, 5e-4}},      {"two_cubes_overlap", {1e-5, 5e-4}},
    {"real_mr_kmeans", {1.5e-4, 3e-3}},
};

void PrintTo(const ConfigCase& c, std::ostream* os) { *os << c.config; }

}  // namespace

class ConfigAgreement : public GlTest, public ::testing::WithParamInterface<ConfigCase> {};

TEST_P(ConfigAgreement, GlMatchesCpu) {
    const ConfigCase& c = GetParam();
    SceneDesc d = small_config(c.config);
    if (d.data.kind == DataDesc::Kind::Files &&
        !mvr::testing::require_file(d.data.ct, "insighttoolkit5-examples"))
        return;
    Scene s = build_scene(d);
    ASSERT_FALSE(s.plan.volumes.empty());
    Image cpu = render_scene(s);
    gl::GlRenderer r;
    Image gl = r.render_image(context(), s.plan.volumes, s.camera, s.plan.settings);
    EXPECT_GT(coverage(cpu), 0.05) << "test setup: the scene is almost empty";
    expect_close(gl, cpu, c.tol, c.config);
    EXPECT_EQ(r.counters().compiles, 1);
}

INSTANTIATE_TEST_SUITE_P(SampleConfigs, ConfigAgreement, ::testing::ValuesIn(kConfigs),
                         [](const auto& info) { return std::string(info.param.config); });

// The residual of the phantom scenes is the 8-bit masks: llvmpipe filters R8 textures in
// fixed point and rounds the filtered mask fraction to 1/255. With 16-bit masks the two
// backends agree about 40 times more closely, which is the evidence for that explanation.
TEST_F(GlTest, SixteenBitMasksRemoveMostOfTheResidual) {
    Scene s = build_scene(small_config("default"));
    Image cpu = render_scene(s);
    gl::GlRenderer r;
    r.set_mask_bits(16);
    Image gl = r.render_image(context(), s.plan.volumes, s.camera, s.plan.settings);
    expect_close(gl, cpu, {2e-5, 1e-3}, "default, 16-bit masks");
    r.set_mask_bits(8);
    Image gl8 = r.render_image(context(), s.plan.volumes, s.camera, s.plan.settings);
    EXPECT_GT(image_error(gl8, cpu).max_abs, 2 * image_error(gl, cpu).max_abs)
        << "8-bit masks should be the larger part of the difference";
    EXPECT_EQ(r.counters().mask_uploads, 2);
    EXPECT_EQ(r.counters().compiles, 1) << "the mask format is not part of the program";
}

// ---- analytic slabs: T = (1 - a)^(L / u), C = c (1 - T), for every pixel's chord L ---------

namespace {

struct SlabCase {
    double ds, a, tilt_degrees;
    bool parallel;
};

void PrintTo(const SlabCase& c, std::ostream* os) {
    *os << "ds " << c.ds << " a " << c.a << " tilt " << c.tilt_degrees
        << (c.parallel ? " parallel" : " perspective");
}

// A homogeneous slab: 40 x 40 x 9 voxels of one value, spacing 1 x 1 x 0.75 mm (6 mm thick),
// constant colour and opacity a per unit distance 2 mm, turned by `tilt` about the x axis.
RenderVolume slab(double a, double tilt) {
    auto g = std::make_shared<Grid>();
    g->dims = {40, 40, 9};
    g->type = ScalarType::Int16;
    g->set_geometry({-19.5, -19.5, -3}, {1, 1, 0.75}, {1, 0, 0, 0, 1, 0, 0, 0, 1});
    g->allocate();
    for (size_t i = 0; i < g->voxel_count(); ++i) g->set_stored(i, 100);
    RenderVolume v;
    v.name = "slab";
    v.grid = g;
    v.crop = IndexBox::whole(*g);
    v.tf.color = {{0, 0.8, 0.5, 0.2}, {200, 0.8, 0.5, 0.2}};
    v.tf.opacity = {{0, a}, {200, a}};
    v.tf.unit_distance = 2.0;
    v.transform = Mat4::rotate(tilt, {1, 0, 0});
    return v;
}

}  // namespace

class SlabAgreement : public GlTest, public ::testing::WithParamInterface<SlabCase> {};

TEST_P(SlabAgreement, BothBackendsIntegrateTheSlabExactly) {
    const SlabCase& c = GetParam();
    std::vector<RenderVolume> vols = {slab(c.a, c.tilt_degrees)};
    Camera cam;
    cam.position = {0, -8, 60};
    cam.focal_point = {0, 0, 0};
    cam.view_up = {0, 1, 0};
    cam.view_angle = 45;
    cam.parallel = c.parallel;
    cam.parallel_scale = 24;
    RenderSettings st;
    st.width = st.height = 64;
    st.sample_distance = c.ds;
    st.termination = 1.0;  // no early termination: the whole chord counts
    Image cpu = render_cpu(vols, cam, st);
    gl::GlRenderer r;
    Image gl = r.render_image(context(), vols, cam, st);

    // The closed form per pixel, with the chord from the double-precision slab test.
    const RenderVolume& v = vols[0];
    bool ok = true;
    Mat4 w2i = inverse(v.index_to_world(), &ok);
    double lo[3], hi[3];
    v.index_bounds(lo, hi);
    RayGenerator rays(cam, st.width, st.height);
    Image exact(st.width, st.height);
    int hit = 0;
    for (int y = 0; y < st.height; ++y)
        for (int x = 0; x < st.width; ++x) {
            Ray ray = rays.pixel_ray(x, y);
            RayInterval iv = intersect_volume(w2i, lo, hi, ray.origin, ray.dir, c.ds, 0, 1e300);
            double L = iv.empty() ? 0 : iv.t_out - iv.t_in;
            double alpha = 1 - std::pow(1 - c.a, L / v.tf.unit_distance);
            float* e = exact.pixel(x, y);
            e[0] = static_cast<float>(0.8 * alpha);
            e[1] = static_cast<float>(0.5 * alpha);
            e[2] = static_cast<float>(0.2 * alpha);
            e[3] = static_cast<float>(alpha);
            hit += L > 0;
        }
    ASSERT_GT(hit, st.width * st.height / 4) << "test setup: the slab must fill the view";
    // Measured: GL within 1e-5 of the closed form (float slab test and compositing), CPU
    // within 2e-6.
    ImageError eg = image_error(gl, exact), ec = image_error(cpu, exact);
    std::printf("[ measured ] slab: GL vs exact max %.3g rmse %.3g, CPU vs exact max %.3g\n",
                eg.max_abs, eg.rmse, ec.max_abs);
    EXPECT_LE(eg.max_abs, 5e-5) << eg.str() << "; " << worst_pixel(gl, exact);
    EXPECT_LE(ec.max_abs, 5e-5) << ec.str() << "; " << worst_pixel(cpu, exact);
    expect_close(gl, cpu, {2e-5, 5e-5}, "slab");
}

INSTANTIATE_TEST_SUITE_P(
    Slabs, SlabAgreement,
    ::testing::Values(SlabCase{1.0, 0.3, 0, true}, SlabCase{0.3, 0.3, 35, true},
                      SlabCase{2.7, 0.3, 60, true}, SlabCase{0.5, 0.01, 20, false},
                      SlabCase{0.5, 0.9, 50, false}, SlabCase{1.3, 0.999, 70, true},
                      SlabCase{0.25, 0.999, 10, false}, SlabCase{5.0, 0.05, 45, false}));

// ---- overlap modes, permutations, many volumes ------------------------------------------

namespace {

Scene cubes(int count, int size, double gap, OverlapMode mode, int px = 96) {
    SceneDesc d;
    d.file = "<test>";
    d.data.kind = DataDesc::Kind::Cubes;
    d.data.cubes.count = count;
    d.data.cubes.size = size;
    d.data.cubes.gap = gap;
    d.render.width = d.render.height = px;
    d.render.overlap = mode;
    d.render.subspace_length = 16;
    d.camera.view = "anterior";
    d.camera.azimuth = 30;
    d.camera.elevation = 20;
    d.render.sample_distance = 2.0;
    // Thick samples: where cubes overlap, one sample of each meets in a slot with a large
    // opacity, which is where the overlap modes differ most.
    Scene s = build_scene(d);
    for (auto& v : s.plan.volumes) v.tf.opacity = {{0.0, 0.0}, {1.0, 0.8}};
    return s;
}

}  // namespace

// Two slabs in the same place (red, a = 0.5; blue, a = 0.1) and a cube through them: every
// sample of the overlap meets another in its slot, where the modes differ most.
std::vector<RenderVolume> overlapping_slabs() {
    std::vector<RenderVolume> v = {slab(0.5, 20), slab(0.1, 20), slab(0.3, -35)};
    v[0].tf.color = {{0, 1, 0.1, 0.1}, {200, 1, 0.1, 0.1}};
    v[1].tf.color = {{0, 0.1, 0.2, 1}, {200, 0.1, 0.2, 1}};
    v[2].transform = Mat4::translate({6, 0, 0}) * Mat4::scale({0.5, 0.5, 3}) * v[2].transform;
    return v;
}

Camera slab_camera() {
    Camera cam;
    cam.position = {10, -30, 50};
    cam.focal_point = {0, 0, 0};
    cam.view_up = {0, 1, 0};
    return cam;
}

TEST_F(GlTest, OverlapModesMatchCpu) {
    std::vector<RenderVolume> vols = overlapping_slabs();
    std::vector<Image> per_mode;
    for (OverlapMode m :
         {OverlapMode::Sequential, OverlapMode::Weighted, OverlapMode::Extinction}) {
        RenderSettings st;
        st.width = st.height = 80;
        st.overlap = m;
        st.subspace_length = 16;
        gl::GlRenderer r;
        Image gl = r.render_image(context(), vols, slab_camera(), st);
        ASSERT_GT(coverage(gl), 0.2);
        expect_close(gl, render_cpu(vols, slab_camera(), st), {5e-6, 1e-4},
                     std::string("overlapping slabs, ") + overlap_name(m));
        per_mode.push_back(gl);
        EXPECT_NE(r.source().find("Overlap \"" + std::string(overlap_name(m)) + "\""),
                  std::string::npos)
            << "the program should hold this overlap mode's code";
    }
    // The modes differ by far more than the backends do (else this would not test them).
    EXPECT_GT(image_error(per_mode[0], per_mode[1]).max_abs, 0.02);
    EXPECT_GT(image_error(per_mode[1], per_mode[2]).max_abs, 0.01);
}

TEST_F(GlTest, WeightedAndExtinctionDoNotDependOnVolumeOrder) {
    std::vector<RenderVolume> vols = overlapping_slabs();
    std::vector<RenderVolume> rev(vols.rbegin(), vols.rend());
    for (OverlapMode m : {OverlapMode::Weighted, OverlapMode::Extinction}) {
        RenderSettings st;
        st.width = st.height = 80;
        st.overlap = m;
        gl::GlRenderer r;
        Image a = r.render_image(context(), vols, slab_camera(), st);
        Image b = r.render_image(context(), rev, slab_camera(), st);
        // Only the order of float sums differs.
        ImageError e = image_error(a, b);
        std::printf("[ measured ] %s, reversed order: max %.3g\n", overlap_name(m), e.max_abs);
        EXPECT_LE(e.max_abs, 2e-6) << overlap_name(m) << ": " << e.str();
        EXPECT_EQ(r.counters().compiles, 1) << "the same plan: one program";
    }
}

TEST_F(GlTest, SubspaceLengthDoesNotChangeThePicture) {
    Scene s = cubes(3, 32, -0.5, OverlapMode::Extinction);
    gl::GlRenderer r;
    Image ref = r.render_image(context(), s.plan.volumes, s.camera, s.plan.settings);
    for (int K : {1, 7, 50}) {
        RenderSettings st = s.plan.settings;
        st.subspace_length = K;
        Image im = r.render_image(context(), s.plan.volumes, s.camera, st);
        EXPECT_LE(image_error(im, ref).max_abs, 1e-6) << "K " << K;
    }
    EXPECT_EQ(r.counters().compiles, 4) << "K is compiled into multi-volume programs";
}

// The draw covers only the tiles the volumes project to (footprint.h): with the cubes far
// apart most of the viewport runs no fragment, and the picture is still the CPU's.
TEST_F(GlTest, DrawsOnlyWhereTheVolumesProject) {
    Scene s = cubes(3, 32, 4.0, OverlapMode::Extinction);
    gl::GlRenderer r;
    Image gl = r.render_image(context(), s.plan.volumes, s.camera, s.plan.settings);
    Image cpu = render_cpu(s.plan.volumes, s.camera, s.plan.settings);
    EXPECT_GT(coverage(cpu), 0.005) << "test setup: the cubes must be on screen";
    expect_close(gl, cpu, {5e-6, 5e-4}, "three cubes 4 apart");
    const gl::GlCounters& c = r.counters();
    EXPECT_EQ(c.viewport_pixels, 96 * 96);
    EXPECT_GT(c.pixels_drawn, 0);
    EXPECT_LT(c.pixels_drawn, c.viewport_pixels / 2) << "the footprint left nothing out";
    EXPECT_NE(c.str().find("of the viewport"), std::string::npos);
    // The cubes' footprints are apart (but for a tile where two meet, grown by their margins):
    // almost every tile runs a one-volume program.
    EXPECT_GT(c.pixels_subset, c.pixels_drawn * 9 / 10);
    EXPECT_GE(c.subset_compiles, 1);
    EXPECT_NE(c.str().find("programs of fewer volumes"), std::string::npos);
}

// Each tile runs the program of the volumes its rays can meet: the outer cubes' own tiles
// one-volume programs, where two cubes overlap a program of those two, where all three meet
// the scene's. The picture is the CPU's either way, and those programs are built once (a
// camera move or a transfer-function edit builds nothing).
TEST_F(GlTest, TilesRunTheProgramOfTheVolumesTheyCanSee) {
    Scene s = cubes(3, 32, -0.5, OverlapMode::Extinction);
    gl::GlRenderer r;
    Image gl = r.render_image(context(), s.plan.volumes, s.camera, s.plan.settings);
    Image cpu = render_cpu(s.plan.volumes, s.camera, s.plan.settings);
    expect_close(gl, cpu, {5e-6, 5e-4}, "three cubes at 50% overlap");
    const gl::GlCounters& c = r.counters();
    EXPECT_GT(c.pixels_subset, 0) << "the outer cubes have tiles of their own";
    EXPECT_LT(c.pixels_subset, c.pixels_drawn) << "where all three meet, the scene's program runs";
    const int built = c.subset_compiles;
    // The cubes share one grid, so their one-volume programs have one source; a second
    // program is one of two cubes.
    EXPECT_GE(built, 2) << "a one-volume program and one of two cubes at least";
    Camera moved = s.camera;
    moved.position = moved.position + Vec3{3, -2, 1};
    Image gl2 = r.render_image(context(), s.plan.volumes, moved, s.plan.settings);
    expect_close(gl2, render_cpu(s.plan.volumes, moved, s.plan.settings), {5e-6, 5e-4}, "camera moved");
    // (Still reaching kStiffOpacity, as the cubes' ramp: an edit across 0.75 switches
    // program, tests/gl/program_test.cpp.)
    s.plan.volumes[0].tf.opacity = {{0, 0.0}, {1, 0.9}};
    Image gl3 = r.render_image(context(), s.plan.volumes, s.camera, s.plan.settings);
    expect_close(gl3, render_cpu(s.plan.volumes, s.camera, s.plan.settings), {5e-6, 5e-4}, "TF edited");
    EXPECT_EQ(c.subset_compiles, built);
    EXPECT_EQ(c.compiles, 1);
}

// More volumes than VTK's 10 ports, each with its own mask, all in one atlas page.
TEST_F(GlTest, TwelveMaskedVolumes) {
    SceneDesc d = default_scene();
    d.data.phantom.size = 48;
    d.render.width = d.render.height = 96;
    Scene s = build_scene(d);
    std::vector<RenderVolume> vols;
    for (int i = 0; i < 4; ++i)
        for (const RenderVolume& v : s.plan.volumes) {
            RenderVolume c = v;
            c.name = v.name + std::to_string(i);
            // Spread in a 2 x 2 block, partly overlapping.
            c.transform =
                Mat4::translate({(i % 2) * 30.0 - 15, 0, (i / 2) * 30.0 - 15}) * v.transform;
            vols.push_back(c);
        }
    ASSERT_EQ(vols.size(), 12u);
    Camera cam = scene_camera(d.camera, vols);
    Image cpu = render_cpu(vols, cam, s.plan.settings);
    gl::GlRenderer r;
    Image gl = r.render_image(context(), vols, cam, s.plan.settings);
    EXPECT_GT(coverage(cpu), 0.1);
    expect_close(gl, cpu, {2e-4, 1e-2}, "12 masked volumes");
    EXPECT_EQ(r.plan().volumes.size(), 12u);
    EXPECT_EQ(r.plan().mask_pages, 1) << "all masks in one atlas page";
    EXPECT_EQ(r.plan().grids.size(), 1u) << "one CT shared by all volumes";
    EXPECT_EQ(r.counters().grid_uploads, 1);
    // The tiles of fewer volumes get their programs over the first frames, at most 2 builds a
    // frame, up to 16; the picture is the CPU's in every frame.
    int before = r.counters().subset_compiles;
    EXPECT_LE(before, 2);
    for (int f = 0; f < 10; ++f) {
        Image again = r.render_image(context(), vols, cam, s.plan.settings);
        EXPECT_LE(r.counters().subset_compiles - before, 2) << "frame " << f;
        before = r.counters().subset_compiles;
        if (f == 9) expect_close(again, cpu, {2e-4, 1e-2}, "12 masked volumes, frame 10");
    }
    EXPECT_GT(r.counters().subset_compiles, 2) << "later frames built more";
    EXPECT_LE(r.counters().subset_compiles, 16);
    EXPECT_GT(r.counters().pixels_subset, 0);
    EXPECT_EQ(r.counters().compiles, 1);
}

// ---- data types, interpolation, camera placements ----------------------------------------

namespace {

// The phantom's CT stored as another type with a rescale that gives the same values (HU),
// so the same transfer functions apply; a few NaN voxels for float.
std::shared_ptr<Grid> retyped(const Grid& ct, ScalarType t) {
    auto g = std::make_shared<Grid>();
    g->dims = ct.dims;
    g->index_to_world = ct.index_to_world;
    g->type = t;
    double slope = 1, icpt = 0;
    if (t == ScalarType::UInt16) icpt = -1024;
    if (t == ScalarType::UInt8) slope = 8, icpt = -1024;
    if (t == ScalarType::Int8) slope = 16;
    g->rescale_slope = slope;
    g->rescale_intercept = icpt;
    g->allocate();
    for (size_t i = 0; i < ct.voxel_count(); ++i) {
        double v = (ct.value(i) - icpt) / slope;
        if (t == ScalarType::UInt8) v = std::clamp(std::round(v), 0.0, 255.0);
        if (t == ScalarType::Int8) v = std::clamp(std::round(v), -128.0, 127.0);
        if (t == ScalarType::UInt16) v = std::clamp(std::round(v), 0.0, 65535.0);
        g->set_stored(i, v);
    }
    if (t == ScalarType::Float32)
        for (size_t i = 0; i < ct.voxel_count(); i += 997) g->set_stored(i, NAN);
    return g;
}

}  // namespace

TEST_F(GlTest, ScalarTypesMatchCpu) {
    SceneDesc d = default_scene();
    d.data.phantom.size = 48;
    d.render.width = d.render.height = 80;
    Scene s = build_scene(d);
    gl::GlRenderer r;
    for (ScalarType t : {ScalarType::UInt16, ScalarType::UInt8, ScalarType::Int8, ScalarType::Int32,
                         ScalarType::Float32, ScalarType::Float64}) {
        auto g = retyped(*s.ct, t);
        std::vector<RenderVolume> vols = s.plan.volumes;
        for (auto& v : vols) v.grid = g;
        Image cpu = render_cpu(vols, s.camera, s.plan.settings);
        Image gl = r.render_image(context(), vols, s.camera, s.plan.settings);
        ASSERT_GT(coverage(cpu), 0.1) << scalar_name(t);
        expect_close(gl, cpu, {2e-4, 1e-2}, std::string("phantom as ") + scalar_name(t));
        EXPECT_EQ(r.plan().grids[0].type, t);
    }
}

TEST_F(GlTest, NearestInterpolationMatchesCpu) {
    SceneDesc d = small_config("default", 96, 48);
    for (auto& t : d.tissues) t.interpolation = Interpolation::Nearest;
    Scene s = build_scene(d);
    gl::GlRenderer r;
    Image gl = r.render_image(context(), s.plan.volumes, s.camera, s.plan.settings);
    // Nearest voxels switch where p + 0.5 crosses a whole number: a float difference of 1e-5
    // voxel in the sample position picks the neighbour there (a few pixels).
    expect_close(gl, render_scene(s), {2e-4, 2e-2}, "default, nearest");
    EXPECT_NE(r.source().find("mvrFetchNearest(mvrGrid0"), std::string::npos);
    EXPECT_NE(r.source().find("mvrFetchMaskNearest(mvrMaskPage0"), std::string::npos);
}

TEST_F(GlTest, CameraInsideAVolumeAndParallelProjection) {
    Scene s = build_scene(small_config("default", 96, 48));
    Vec3 lo, hi;
    s.plan.volumes[0].world_bounds(&lo, &hi);
    Camera inside = s.camera;
    inside.position = (lo + hi) * 0.5 + Vec3{0, (lo.y - hi.y) * 0.2, 0};
    inside.focal_point = inside.position + Vec3{0, 1, 0};
    inside.view_angle = 70;
    Camera par = s.camera;
    par.parallel = true;
    par.parallel_scale = (hi.z - lo.z) * 0.6;
    gl::GlRenderer r;
    for (const Camera& c : {inside, par}) {
        Image cpu = render_cpu(s.plan.volumes, c, s.plan.settings);
        Image gl = r.render_image(context(), s.plan.volumes, c, s.plan.settings);
        ASSERT_GT(coverage(cpu), 0.1);
        expect_close(gl, cpu, {2e-4, 5e-3}, c.parallel ? "parallel" : "camera inside");
    }
}

// A table longer than the largest texture wraps over rows (MVR_TABLE_WRAP in the program).
TEST_F(GlTest, LongTablesWrapOverTextureRows) {
    Scene s = build_scene(small_config("two_cubes_overlap", 64, 56, 32));
    RenderSettings st = s.plan.settings;
    st.lut_size = 40000;  // llvmpipe's 2D textures are at most 16384 wide
    gl::GlRenderer r;
    Image gl = r.render_image(context(), s.plan.volumes, s.camera, st);
    EXPECT_TRUE(r.plan().table_wrap);
    EXPECT_NE(r.source().find("#define MVR_TABLE_WRAP"), std::string::npos);
    expect_close(gl, render_cpu(s.plan.volumes, s.camera, st), {1e-5, 5e-4}, "40000-entry tables");
    Image short_tables = r.render_image(context(), s.plan.volumes, s.camera, s.plan.settings);
    EXPECT_FALSE(r.plan().table_wrap);
    EXPECT_EQ(r.source().find("#define MVR_TABLE_WRAP"), std::string::npos);
}

// Pre-integrated rendering (RenderSettings::integrator = preintegrated): GL against the CPU
// backend, which both follow preintegrated_segment() with the same segments and end scalars;
// per-volume programs and the generic one (one loop over the volumes), with masks.
TEST_F(GlTest, PreintegratedMatchesCpu) {
    struct Item {
        std::string name;
        std::vector<RenderVolume> volumes;
        Camera camera;
        RenderSettings settings;
        Tolerance tol;
    };
    std::vector<Item> items;
    for (const auto& c : stability_suite(true)) {
        if (c.name != "step_tf" && c.name != "nan_voxels" && c.name != "int16_full_range" &&
            c.name != "anisotropic_spacing" && c.name != "overlap_32_extinction")
            continue;
        RenderSettings st = c.settings;
        st.integrator = Integrator::Preintegrated;
        if (c.name == "step_tf") st.sample_distance = 1.3;
        if (c.volumes.size() > 8) st.preintegration_size = 64;  // 32 distinct tables
        // Measured: rmse <= 4.3e-6, max abs <= 6e-6 (llvmpipe).
        items.push_back({c.name, c.volumes, c.camera, st, {1e-5, 2e-5}});
    }
    {
        SceneDesc d = small_config("overlapped", 64, 48);
        Scene s = build_scene(d);
        RenderSettings st = s.plan.settings;
        st.integrator = Integrator::Preintegrated;
        st.preintegration_size = 128;
        // Measured: rmse 1.0e-4, max abs 2.0e-3: the 8-bit mask filtering of the exponential
        // path (docs/gl_backend.md).
        items.push_back({"overlapped (masks, int16)", s.plan.volumes, s.camera, st, {1.5e-4, 5e-3}});
    }
    for (const Item& it : items) {
        Image cpu = render_cpu(it.volumes, it.camera, it.settings);
        for (int generic : {0, 1}) {
            if (generic && it.volumes.size() < 2) continue;
            gl::GlRenderer r;
            if (generic) r.set_generic_volume_count(1);
            Image gl = r.render_image(context(), it.volumes, it.camera, it.settings);
            EXPECT_TRUE(r.plan().preintegration());
            expect_close(gl, cpu, it.tol, it.name + (generic ? " (generic)" : ""));
            r.release(window);
        }
    }
}
