#include "ui/scene/stability.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>

namespace mvr {

namespace {

std::shared_ptr<Grid> grid(std::array<int, 3> dims, Vec3 spacing, ScalarType type,
                           const std::function<double(int, int, int)>& f) {
    auto g = std::make_shared<Grid>();
    g->dims = dims;
    g->type = type;
    g->index_to_world = Mat4::scale(spacing);
    g->allocate();
    for (int k = 0; k < dims[2]; ++k)
        for (int j = 0; j < dims[1]; ++j)
            for (int i = 0; i < dims[0]; ++i) g->set_stored(g->index(i, j, k), f(i, j, k));
    return g;
}

TransferFunction constant_tf(double a, Rgb c, double unit = 1.0) {
    TransferFunction tf;
    tf.color = {{0, c.r, c.g, c.b}, {1, c.r, c.g, c.b}};
    tf.opacity = {{0, a}, {1, a}};
    tf.unit_distance = unit;
    return tf;
}

RenderVolume volume(std::shared_ptr<Grid> g, TransferFunction tf, Mat4 t = Mat4{}, std::string name = "v") {
    RenderVolume v;
    v.name = std::move(name);
    v.grid = std::move(g);
    v.crop = IndexBox::whole(*v.grid);
    v.tf = std::move(tf);
    v.transform = t;
    return v;
}

Camera parallel(Vec3 focus, Vec3 dir, Vec3 up, double scale) {
    Camera c;
    c.focal_point = focus;
    c.position = focus - normalize(dir) * (1e4 * scale + 1e4);  // outside every case's box
    c.view_up = up;
    c.parallel = true;
    c.parallel_scale = scale;
    return c;
}

RenderSettings settings(int px, double ds, double termination = 1.0) {
    RenderSettings s;
    s.width = s.height = px;
    s.sample_distance = ds;
    s.termination = termination;
    return s;
}

// Every pixel the same premultiplied colour: c (1 - T), 1 - T.
std::function<Image()> uniform(int px, Rgb c, double T) {
    return [=]() {
        Image im(px, px);
        for (size_t p = 0; p < im.pixel_count(); ++p) {
            float* q = &im.rgba[p * 4];
            q[0] = static_cast<float>(c.r * (1 - T));
            q[1] = static_cast<float>(c.g * (1 - T));
            q[2] = static_cast<float>(c.b * (1 - T));
            q[3] = static_cast<float>(1 - T);
        }
        return im;
    };
}

// A homogeneous slab seen head-on by a parallel camera that sees only the slab.
StabilityCase slab(const std::string& name, double a, double ds, Vec3 spacing, double unit, int nz = 11) {
    const Rgb col{0.9, 0.5, 0.2};
    StabilityCase c;
    c.name = name;
    auto g = grid({40, 40, nz}, spacing, ScalarType::Float32, [](int, int, int) { return 0.5; });
    c.volumes = {volume(g, constant_tf(a, col, unit))};
    Vec3 centre{19.5 * spacing.x, 19.5 * spacing.y, (nz - 1) * 0.5 * spacing.z};
    c.camera = parallel(centre, {0, 0, 1}, {0, 1, 0}, 10 * spacing.x);
    c.settings = settings(8, ds);
    const double L = (nz - 1) * spacing.z;
    const double T = a >= 1 ? 0.0 : std::pow(1 - a, L / unit);
    char buf[160];
    std::snprintf(buf, sizeof buf, "closed form: T = (1 - a)^(L/u), a %g, L %g, u %g", a, L, unit);
    c.expectation = buf;
    c.closed_form = uniform(8, col, T);
    c.tolerance = 2e-5;
    return c;
}

// Opacity reaching 1 (most CT presets end there; issue 21): a slab along z whose scalar ramps
// linearly 0 .. 1000 over its depth L, with a TF whose opacity per unit distance reaches 1.
// The extinction -ln(1 - a) / u is then infinite at a point but integrable: over a stretch
// along which a rises linearly from 0 to 1 its integral is the stretch's length / u. Each
// case is made for one integrator and one step; `aligned` puts samples exactly on the slab's
// faces and its middle (where a = 1), otherwise they sit 0.37 steps off them.
enum class OpacityOneKind { Face, Interior, Stretch };

StabilityCase opacity_one(OpacityOneKind kind, double ds, double unit, bool aligned, Integrator integrator,
                          bool masked = false) {
    const double spacing = 0.05;
    const double L = kind == OpacityOneKind::Stretch ? 2.0 : 1.0;  // mm
    const int nz = static_cast<int>(std::lround(L / spacing)) + 1;
    StabilityCase c;
    char ds_name[32];
    std::snprintf(ds_name, sizeof ds_name, "%g", ds);
    for (char* q = ds_name; *q; ++q)
        if (*q == '.') *q = 'p';
    const char* kname = kind == OpacityOneKind::Face ? "face" : kind == OpacityOneKind::Interior ? "interior" : "stretch";
    c.name = std::string("opacity1_") + kname + "_ds" + ds_name + (unit != 1.0 ? "_u0p5" : "") +
             (masked ? "_masked" : "") + (aligned ? "_aligned_" : "_offgrid_") + integrator_name(integrator);
    auto g = grid({8, 8, nz}, {spacing, spacing, spacing}, ScalarType::Float32,
                  [&](int, int, int k) { return 1000.0 * k / (nz - 1); });
    TransferFunction tf;
    tf.unit_distance = unit;
    const Rgb red{1, 0.2, 0.1}, blue{0.1, 0.3, 1};
    Rgb expect_c{1, 1, 1};
    double T = 0, C_front = 0;
    switch (kind) {
        case OpacityOneKind::Face:
            // a = s / 1000: reaches 1 on the back face. tau = L / u.
            tf.color = {{0, 1, 1, 1}, {1000, 1, 1, 1}};
            tf.opacity = {{0, 0}, {1000, 1}};
            T = std::exp(-L / unit);
            c.expectation = "closed form: a rises linearly to 1 at the back face; T = exp(-L/u)";
            break;
        case OpacityOneKind::Interior:
            // A tent: a = 1 at s = 500 (the slab's middle), 0 at both faces. tau = L / u.
            tf.color = {{0, 1, 1, 1}, {1000, 1, 1, 1}};
            tf.opacity = {{0, 0}, {500, 1}, {1000, 0}};
            T = std::exp(-L / unit);
            c.expectation = "closed form: a tent reaching 1 in the middle; T = exp(-L/u)";
            break;
        case OpacityOneKind::Stretch:
            // a rises to 1 over the front half (red), stays 1 over the back half (blue):
            // opaque, premultiplied colour (1 - e^-tau) red + e^-tau blue, tau = (L/2) / u.
            tf.color = {{0, red.r, red.g, red.b}, {500, red.r, red.g, red.b}, {500, blue.r, blue.g, blue.b},
                        {1000, blue.r, blue.g, blue.b}};
            tf.opacity = {{0, 0}, {500, 1}, {1000, 1}};
            C_front = -std::expm1(-0.5 * L / unit);
            c.expectation = "closed form: a reaches 1 halfway and stays 1; colour (1 - e^-tau) red + e^-tau blue";
            break;
    }
    c.volumes = {volume(g, tf)};
    if (masked) {
        // A label mask that holds the whole slab (255 everywhere): the same closed form, through
        // the masked classifiers of every path.
        auto cs = c.volumes[0].crop.size();
        c.volumes[0].mask = std::make_shared<const std::vector<uint8_t>>(static_cast<size_t>(cs[0]) * cs[1] * cs[2], 255);
    }
    // The camera looks down +z; its distance to the front face is a whole number of steps
    // (aligned) or that plus 0.37 steps.
    const Vec3 focus{3.5 * spacing, 3.5 * spacing, 0.5 * L};
    c.camera = parallel(focus, {0, 0, 1}, {0, 1, 0}, 2 * spacing);
    const double d0 = 1e4 * 2 * spacing + 1e4 - 0.5 * L;  // camera to the front face (parallel())
    const double shift = std::ceil(d0 / ds) * ds - d0 + (aligned ? 0.0 : 0.37 * ds);
    c.camera.position.z -= shift;
    c.settings = settings(8, ds);
    c.settings.integrator = integrator;
    if (kind == OpacityOneKind::Stretch) {
        c.closed_form = [=]() {
            Image im(8, 8);
            for (size_t p = 0; p < im.pixel_count(); ++p) {
                float* q = &im.rgba[p * 4];
                q[0] = static_cast<float>(C_front * red.r + (1 - C_front) * blue.r);
                q[1] = static_cast<float>(C_front * red.g + (1 - C_front) * blue.g);
                q[2] = static_cast<float>(C_front * red.b + (1 - C_front) * blue.b);
                q[3] = 1.0f;
            }
            return im;
        };
    } else {
        c.closed_form = uniform(8, expect_c, T);
    }
    // Half an 8-bit level: 1 - e^-1 must come out as 161 of 255 at every step. The tent at
    // the coarsest step (5 samples a flank, the flanks' non-stiff samples by the midpoint or
    // trapezoid rule) is allowed one level.
    c.tolerance = (kind == OpacityOneKind::Interior && ds >= 0.1 ? 1.0 : 0.5) / 255;
    return c;
}

}  // namespace

std::vector<StabilityCase> opacity_one_cases() {
    std::vector<StabilityCase> out;
    for (Integrator in : {Integrator::Exponential, Integrator::Trapezoid, Integrator::Preintegrated,
                          Integrator::Adaptive})
        for (OpacityOneKind kind : {OpacityOneKind::Face, OpacityOneKind::Interior, OpacityOneKind::Stretch})
            for (double ds : {0.01, 0.025, 0.05, 0.1})
                for (bool aligned : {true, false}) {
                    out.push_back(opacity_one(kind, ds, 1.0, aligned, in));
                    if (kind == OpacityOneKind::Face && aligned) out.push_back(opacity_one(kind, ds, 0.5, aligned, in));
                    if (kind != OpacityOneKind::Interior && !aligned)
                        out.push_back(opacity_one(kind, ds, 1.0, aligned, in, true));
                }
    return out;
}

std::vector<StabilityCase> stability_suite(bool quick) {
    std::vector<StabilityCase> out;
    // Very opaque media with tiny and huge steps (the huge step is larger than the slab: one
    // sample carries the whole partial length).
    out.push_back(slab("opacity_0.999_tiny_step", 0.999, 0.01, {1, 1, 1}, 1));
    out.push_back(slab("opacity_0.999_huge_step", 0.999, 50, {1, 1, 1}, 1));
    out.push_back(slab("opacity_1_tiny_step", 1.0, 0.01, {1, 1, 1}, 1));
    out.push_back(slab("opacity_1_huge_step", 1.0, 50, {1, 1, 1}, 1));
    out.push_back(slab("faint_0.01_huge_step", 0.01, 1e4, {1, 1, 1}, 1));
    // Huge and tiny voxel spacings (units scale with them).
    out.push_back(slab("spacing_1e-3_mm", 0.3, 5e-4, {1e-3, 1e-3, 1e-3}, 1e-3));
    out.push_back(slab("spacing_1e3_mm", 0.3, 500, {1e3, 1e3, 1e3}, 1e3));
    {
        // A step-function transfer function on a ramp: opacity jumps 0 -> a at s = 0.5.
        StabilityCase c;
        c.name = "step_tf";
        const int n = 41;
        auto g = grid({16, 16, n}, {1, 1, 1}, ScalarType::Float32, [&](int, int, int k) { return k / double(n - 1); });
        TransferFunction tf;
        tf.color = {{0, 1, 1, 1}, {1, 1, 1, 1}};
        const double a = 0.05;
        tf.opacity = {{0, 0}, {0.5, 0}, {0.5, a}, {1, a}};
        c.volumes = {volume(g, tf)};
        c.camera = parallel({7.5, 7.5, 20}, {0, 0, 1}, {0, 1, 0}, 4);
        c.settings = settings(8, 0.5);
        // Opaque part: z in (20, 40], L = 20. The step in the samples is off by up to ds/2, an
        // optical depth error of sigma ds / 2: first order.
        double T = std::pow(1 - a, 20.0);
        c.expectation = "closed form: T = (1 - a)^20 (the half above the step); first order in ds";
        c.closed_form = uniform(8, {1, 1, 1}, T);
        c.tolerance = 0.5 * 0.5 * -std::log(1 - a) * T + 1e-4;
        out.push_back(c);
    }
    {
        // Rays exactly in the planes of the box faces, along edges and through corners: pixel
        // centres land on x, y = 0, 1, ..., 10 (the box spans 0..10).
        StabilityCase c;
        c.name = "rays_along_faces";
        auto g = grid({11, 11, 11}, {1, 1, 1}, ScalarType::Float32, [](int, int, int) { return 0.5; });
        const Rgb col{0.2, 0.6, 0.9};
        c.volumes = {volume(g, constant_tf(0.2, col))};
        c.camera = parallel({5, 5, 5}, {0, 0, 1}, {0, 1, 0}, 5.5);
        c.settings = settings(11, 0.37);
        double T = std::pow(0.8, 10.0);
        c.expectation = "closed form inside; rays on the faces may count as inside or outside";
        c.closed_form = [=]() {
            Image im = uniform(11, col, T)();
            // Faces: rounding decides; either answer is right, NaN is not. Mark "don't care".
            for (int y = 0; y < 11; ++y)
                for (int x = 0; x < 11; ++x)
                    if (x == 0 || y == 0 || x == 10 || y == 10)
                        for (int q = 0; q < 4; ++q) im.pixel(x, y)[q] = NAN;
            return im;
        };
        c.tolerance = 2e-5;
        out.push_back(c);
    }
    {
        StabilityCase c;
        c.name = "ray_through_edge_and_corner";
        auto g = grid({11, 11, 11}, {1, 1, 1}, ScalarType::Float32, [](int i, int j, int k) { return (i + j + k) / 30.0; });
        TransferFunction tf;
        tf.color = {{0, 1, 0, 0}, {1, 0, 0, 1}};
        tf.opacity = {{0, 0.1}, {1, 0.9}};
        c.volumes = {volume(g, tf)};
        // The central ray through the corner (10, 10, 10) along the diagonal, others through
        // edges.
        c.camera.position = {30, 30, 30};
        c.camera.focal_point = {10, 10, 10};
        c.camera.view_up = {0, 0, 1};
        c.camera.view_angle = 60;
        c.settings = settings(17, 0.25);
        c.expectation = "reference";
        c.tolerance = 0.03;
        out.push_back(c);
    }
    {
        StabilityCase c;
        c.name = "camera_inside";
        auto g = grid({21, 21, 21}, {1, 1, 1}, ScalarType::Float32, [](int i, int, int) { return i / 20.0; });
        TransferFunction tf;
        tf.color = {{0, 0.8, 0.8, 0.2}, {1, 0.2, 0.8, 0.8}};
        tf.opacity = {{0, 0.02}, {1, 0.2}};
        c.volumes = {volume(g, tf)};
        c.camera.position = {10, 10, 10};
        c.camera.focal_point = {20, 13, 11};
        c.camera.view_up = {0, 0, 1};
        c.camera.view_angle = 90;
        c.settings = settings(16, 0.5);
        c.expectation = "reference";
        c.tolerance = 0.01;
        out.push_back(c);
    }
    {
        StabilityCase c;
        c.name = "camera_far";
        auto g = grid({21, 21, 21}, {5, 5, 5}, ScalarType::Float32, [](int i, int j, int) { return (i + j) / 40.0; });
        TransferFunction tf;
        tf.color = {{0, 1, 1, 1}, {1, 1, 0.5, 0}};
        tf.opacity = {{0, 0.01}, {1, 0.05}};
        c.volumes = {volume(g, tf)};
        c.camera.focal_point = {50, 50, 50};
        c.camera.position = {50 + 1e6, 50 + 3e5, 50 + 2e5};
        c.camera.view_up = {0, 0, 1};
        c.camera.view_angle = 0.008;
        c.settings = settings(16, 2.5);
        c.expectation = "reference";
        c.tolerance = 0.01;
        out.push_back(c);
    }
    {
        StabilityCase c;
        c.name = "anisotropic_spacing";
        auto g = grid({24, 24, 5}, {0.5, 0.5, 25}, ScalarType::Int16,
                      [](int i, int j, int k) { return 100 * ((i / 4 + j / 4 + k) % 3); });
        TransferFunction tf;
        tf.color = {{0, 0.1, 0.1, 0.9}, {200, 0.9, 0.9, 0.1}};
        tf.opacity = {{0, 0.0}, {200, 0.1}};
        c.volumes = {volume(g, tf)};
        c.camera.position = {-40, -30, 200};
        c.camera.focal_point = {6, 6, 50};
        c.camera.view_up = {0, 0, 1};
        c.camera.view_angle = 40;
        c.settings = settings(24, 0.25);
        c.expectation = "reference";
        c.tolerance = 0.02;
        out.push_back(c);
    }
    {
        // A single voxel: its box is +-0.5 voxel (4 mm) on every axis.
        StabilityCase c;
        c.name = "volume_1x1x1";
        auto g = grid({1, 1, 1}, {4, 4, 4}, ScalarType::UInt8, [](int, int, int) { return 1; });
        const Rgb col{1, 0.3, 0.3};
        c.volumes = {volume(g, constant_tf(0.3, col))};
        c.camera = parallel({0, 0, 0}, {0, 0, 1}, {0, 1, 0}, 1.5);
        c.settings = settings(4, 0.7);
        c.expectation = "closed form: L = 4 mm";
        c.closed_form = uniform(4, col, std::pow(0.7, 4.0));
        c.tolerance = 2e-5;
        out.push_back(c);
    }
    {
        StabilityCase c;
        c.name = "one_slice";
        auto g = grid({16, 16, 1}, {1, 1, 3}, ScalarType::Int16, [](int, int, int) { return 7; });
        const Rgb col{0.3, 1, 0.3};
        TransferFunction tf = constant_tf(0.4, col);
        tf.color = {{0, 0.3, 1, 0.3}, {10, 0.3, 1, 0.3}};
        tf.opacity = {{0, 0.4}, {10, 0.4}};
        c.volumes = {volume(g, tf)};
        c.camera = parallel({7.5, 7.5, 0}, {0, 0, 1}, {0, 1, 0}, 3);
        c.settings = settings(8, 0.5);
        c.expectation = "closed form: one slice is one voxel thick, L = 3 mm";
        c.closed_form = uniform(8, col, std::pow(0.6, 3.0));
        c.tolerance = 2e-5;
        out.push_back(c);
    }
    {
        // A tissue whose label is absent has an empty crop box: it is left out, the rest is
        // unchanged.
        StabilityCase c = slab("absent_label", 0.3, 0.5, {1, 1, 1}, 1);
        RenderVolume empty = c.volumes[0];
        empty.name = "absent";
        empty.crop = IndexBox{};
        c.volumes.insert(c.volumes.begin(), empty);
        out.push_back(c);
    }
    {
        StabilityCase c;
        c.name = "nan_voxels";
        auto g = grid({16, 16, 16}, {1, 1, 1}, ScalarType::Float32, [](int i, int j, int k) {
            return ((i * 7 + j * 3 + k) % 11 == 0) ? std::numeric_limits<double>::quiet_NaN() : (i + k) / 30.0;
        });
        TransferFunction tf;
        tf.color = {{0, 1, 1, 1}, {1, 1, 0, 0}};
        tf.opacity = {{0, 0.05}, {1, 0.3}};
        c.volumes = {volume(g, tf)};
        c.camera.position = {-20, -25, 30};
        c.camera.focal_point = {7.5, 7.5, 7.5};
        c.camera.view_up = {0, 0, 1};
        c.settings = settings(16, 0.5);
        c.expectation = "reference (NaN voxels are no data: valid neighbours interpolated)";
        c.tolerance = 2e-3;
        out.push_back(c);
    }
    {
        StabilityCase c;
        c.name = "int16_full_range";
        auto g = grid({64, 8, 8}, {1, 1, 1}, ScalarType::Int16,
                      [](int i, int, int) { return -32768.0 + 65535.0 * i / 63.0; });
        TransferFunction tf;
        tf.color = {{-32768, 0, 0, 1}, {32767, 1, 0, 0}};
        tf.opacity = {{-32768, 0.0}, {0, 0.01}, {32767, 0.3}};
        c.volumes = {volume(g, tf)};
        c.camera = parallel({31.5, 3.5, 3.5}, {1, 0, 0}, {0, 0, 1}, 3);
        c.settings = settings(8, 0.5);
        c.expectation = "reference";
        c.tolerance = 0.01;
        out.push_back(c);
    }
    for (int n : {32, 100}) {
        for (OverlapMode m : {OverlapMode::Sequential, OverlapMode::Weighted, OverlapMode::Extinction}) {
            // n boxes at one place, different colours and opacities.
            StabilityCase c;
            c.name = "overlap_" + std::to_string(n) + "_" + overlap_name(m);
            auto g = grid({12, 12, 11}, {1, 1, 1}, ScalarType::Float32, [](int, int, int) { return 0.5; });
            double tau = 0, r = 0, gg = 0, b = 0;
            for (int i = 0; i < n; ++i) {
                double a = 0.002 + 0.01 * ((i * 37) % 11) / 11.0;
                Rgb col{(i % 3) / 2.0, ((i / 3) % 3) / 2.0, ((i / 9) % 3) / 2.0};
                c.volumes.push_back(volume(g, constant_tf(a, col), Mat4{}, "v" + std::to_string(i)));
                double t = -std::log(1 - a) * 10.0;
                tau += t, r += t * col.r, gg += t * col.g, b += t * col.b;
            }
            c.camera = parallel({5.5, 5.5, 5}, {0, 0, 1}, {0, 1, 0}, 2);
            c.settings = settings(6, 0.5);
            c.settings.overlap = m;
            if (m == OverlapMode::Extinction) {
                double T = std::exp(-tau);
                c.expectation = "closed form: exp(-sum tau), colour sum(tau c)/sum(tau)";
                c.closed_form = uniform(6, {r / tau, gg / tau, b / tau}, T);
                c.tolerance = 1e-4;
            } else {
                // Sequential's order effect within a slot shrinks with the step, so against the
                // 8x finer reference it differs by O(ds) (measured 3e-3).
                c.expectation = "reference";
                c.tolerance = m == OverlapMode::Sequential ? 6e-3 : 2e-3;
            }
            c.check_order_independence = m != OverlapMode::Sequential;
            out.push_back(c);
        }
    }
    {
        // Float accumulation drift: 1e5 steps of a tiny opacity along one ray.
        StabilityCase c;
        c.name = "long_ray_1e5_steps";
        const int n = quick ? 101 : 1001;
        auto g = grid({n, 2, 2}, {1, 1, 1}, ScalarType::Float32, [](int, int, int) { return 0.5; });
        const Rgb col{1, 1, 1};
        const double a = 1e-5;
        c.volumes = {volume(g, constant_tf(a, col))};
        c.camera = parallel({(n - 1) / 2.0, 0.5, 0.5}, {1, 0, 0}, {0, 0, 1}, 0.4);
        c.settings = settings(2, (n - 1) / 1e5);
        c.expectation = "closed form: T = (1 - 1e-5)^" + std::to_string(n - 1);
        c.closed_form = uniform(2, col, std::pow(1 - a, n - 1.0));
        c.tolerance = 1e-6;
        out.push_back(c);
    }
    for (auto& c : opacity_one_cases()) out.push_back(std::move(c));
    return out;
}

Image expected_image(const StabilityCase& c) {
    if (c.closed_form) return c.closed_form();
    ReferenceSettings rs;
    rs.refine = 8;
    return render_reference(c.volumes, c.camera, c.settings, rs);
}

void score(const Image& im, const Image& expected, const StabilityCase& c, CheckResult& r) {
    r.non_finite = count_non_finite(im);
    r.out_of_range = count_outside(im, 0, 1);
    double sum = 0;
    size_t n = 0;
    for (size_t i = 0; i < im.rgba.size() && i < expected.rgba.size(); ++i) {
        float e = expected.rgba[i];
        if (std::isnan(e)) continue;  // "don't care" pixels of the closed form
        double d = std::fabs(static_cast<double>(im.rgba[i]) - e);
        if (!std::isfinite(d)) continue;
        r.max_error = std::max(r.max_error, d);
        sum += d * d;
        ++n;
    }
    r.rmse = n ? std::sqrt(sum / n) : 0;
    r.passed = r.non_finite == 0 && r.out_of_range == 0 && r.max_error <= c.tolerance;
}

CheckResult check_case_cpu(const StabilityCase& c) {
    CheckResult r;
    r.name = c.name;
    r.backend = "cpu";
    r.expectation = c.expectation;
    r.tolerance = c.tolerance;
    auto t0 = std::chrono::steady_clock::now();
    Image im = render_cpu(c.volumes, c.camera, c.settings);
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    score(im, expected_image(c), c, r);
    if (c.check_order_independence) {
        std::vector<RenderVolume> rev(c.volumes.rbegin(), c.volumes.rend());
        double d = image_error(render_cpu(rev, c.camera, c.settings), im).max_abs;
        if (d > 1e-5) {
            r.passed = false;
            char buf[96];
            std::snprintf(buf, sizeof buf, "order dependent: %.2g", d);
            r.note = buf;
        }
    }
    return r;
}

std::string check_table(const std::vector<CheckResult>& results) {
    std::string s;
    char buf[400];
    std::snprintf(buf, sizeof buf, "%-32s %-7s %11s %11s %5s %8s  %s\n", "case", "backend", "max error",
                  "tolerance", "NaN", "time", "result");
    s += buf;
    int failed = 0;
    for (const auto& r : results) {
        std::snprintf(buf, sizeof buf, "%-32s %-7s %11.3g %11.3g %5zu %6.1fms  %s%s%s\n", r.name.c_str(),
                      r.backend.c_str(), r.max_error, r.tolerance, r.non_finite, r.seconds * 1e3,
                      r.passed ? "ok" : "FAIL", r.note.empty() ? "" : " -- ", r.note.c_str());
        s += buf;
        failed += !r.passed;
    }
    std::snprintf(buf, sizeof buf, "%zu checks, %d failed\n", results.size(), failed);
    s += buf;
    return s;
}

}  // namespace mvr
