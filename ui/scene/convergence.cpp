#include "ui/scene/convergence.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>

#include "plugin/core/image.h"

namespace mvr {

namespace {

constexpr double kPi = 3.14159265358979323846;

RenderVolume convergence_volume(bool step) {
    auto g = std::make_shared<Grid>();
    g->dims = {12, 12, 48};
    g->type = ScalarType::Float32;
    g->index_to_world = Mat4::scale({1, 1, 1});
    g->allocate();
    for (int k = 0; k < 48; ++k)
        for (int j = 0; j < 12; ++j)
            for (int i = 0; i < 12; ++i)
                g->set_stored(g->index(i, j, k), 0.5 + 0.35 * std::sin(2 * kPi * k / 29.0 + 0.3 * i + 0.2 * j));
    RenderVolume v;
    v.name = step ? "step" : "smooth";
    v.grid = g;
    v.crop = IndexBox::whole(*g);
    v.tf.color = {{0, 1.0, 0.3, 0.1}, {1, 0.2, 0.5, 1.0}};
    if (step)
        v.tf.opacity = {{0, 0}, {0.5, 0}, {0.5, 0.15}, {1, 0.15}};
    else
        v.tf.opacity = {{0, 0.02}, {1, 0.15}};
    return v;
}

Camera convergence_camera() {
    Camera c;
    c.focal_point = {5.5, 5.5, 23.5};
    // Slightly oblique, so rays cross the trilinear cells in general position.
    Vec3 dir = normalize(Vec3{0.07, 0.04, 1.0});
    c.position = c.focal_point - dir * 200.0;
    c.view_up = {0, 1, 0};
    c.parallel = true;
    c.parallel_scale = 3.0;
    return c;
}

double slope(const std::vector<double>& x, const std::vector<double>& y) {
    double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
    for (size_t i = 0; i < x.size(); ++i) {
        if (!(y[i] > 0)) continue;
        double a = std::log(x[i]), b = std::log(y[i]);
        n += 1, sx += a, sy += b, sxx += a * a, sxy += a * b;
    }
    double d = n * sxx - sx * sx;
    return d > 0 ? (n * sxy - sx * sy) / d : 0.0;
}

Image convergence_reference(const std::vector<RenderVolume>& vols, const Camera& cam, bool step,
                            double finest) {
    RenderSettings base;
    base.width = base.height = 8;
    base.termination = 1.0;
    base.threads = 1;
    base.sample_distance = finest;
    ReferenceSettings ref;
    // The reference is itself first order at the step: 1/1024 of the finest step keeps
    // its error (sigma ds_ref / 2 per crossing) below 1e-5.
    ref.refine = step ? 1024 : 64;
    return render_reference(vols, cam, base, ref);
}

}  // namespace

std::vector<RenderVolume> convergence_scene(bool step, Camera* camera) {
    if (camera) *camera = convergence_camera();
    return {convergence_volume(step)};
}

std::vector<ToleranceRow> measure_adaptive(const std::vector<double>& tolerances) {
    std::vector<ToleranceRow> out;
    const Camera cam = convergence_camera();
    for (bool step : {false, true}) {
        std::vector<RenderVolume> vols = {convergence_volume(step)};
        const Image expected = convergence_reference(vols, cam, step, 0.125);
        for (double tol : tolerances) {
            RenderSettings st;
            st.width = st.height = 8;
            st.termination = 1.0;
            st.threads = 1;
            st.sample_distance = 1.0;
            st.integrator = Integrator::Adaptive;
            st.tolerance = tol;
            RenderStats stats;
            auto t0 = std::chrono::steady_clock::now();
            Image im = render_cpu(vols, cam, st, &stats);
            ToleranceRow r;
            r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            r.tf = step ? "step" : "smooth";
            r.tolerance = tol;
            r.error = image_error(im, expected).max_abs;
            r.samples = stats.samples;
            out.push_back(r);
        }
    }
    return out;
}

std::string adaptive_table(const std::vector<ToleranceRow>& rows) {
    std::string s = "tf      tolerance   max error   samples/ray\n";
    char buf[160];
    for (const auto& r : rows) {
        std::snprintf(buf, sizeof buf, "%-7s %9.1e   %9.3e   %8.1f\n", r.tf.c_str(), r.tolerance, r.error,
                      r.samples / 64.0);
        s += buf;
    }
    return s;
}

std::vector<ConvergenceCurve> measure_convergence() {
    const std::vector<double> steps = {1.0, 0.5, 0.25, 0.125};
    std::vector<ConvergenceCurve> out;
    const Camera cam = convergence_camera();
    for (bool step : {false, true}) {
        std::vector<RenderVolume> vols = {convergence_volume(step)};
        RenderSettings base;
        base.width = base.height = 8;
        base.termination = 1.0;
        base.threads = 1;
        const Image expected = convergence_reference(vols, cam, step, steps.back());
        for (Integrator in : {Integrator::Exponential, Integrator::Trapezoid, Integrator::Preintegrated}) {
            ConvergenceCurve c;
            c.tf = step ? "step" : "smooth";
            c.integrator = in;
            c.expected = (step && in != Integrator::Preintegrated) ? 1.0 : 2.0;
            c.tolerance = 0.35;
            for (double h : steps) {
                RenderSettings st = base;
                st.sample_distance = h;
                st.integrator = in;
                auto t0 = std::chrono::steady_clock::now();
                Image im = render_cpu(vols, cam, st);
                c.seconds.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
                c.steps.push_back(h);
                c.errors.push_back(image_error(im, expected).max_abs);
            }
            c.observed = slope(c.steps, c.errors);
            c.passed = std::abs(c.observed - c.expected) <= c.tolerance;
            out.push_back(c);
        }
    }
    return out;
}

std::string convergence_table(const std::vector<ConvergenceCurve>& curves) {
    std::string s;
    char buf[256];
    std::snprintf(buf, sizeof buf, "%-7s %-14s", "tf", "integrator");
    s += buf;
    if (!curves.empty())
        for (double h : curves[0].steps) {
            std::snprintf(buf, sizeof buf, " %10s", ("ds=" + std::to_string(h).substr(0, 4)).c_str());
            s += buf;
        }
    s += "   order  expected  result\n";
    for (const auto& c : curves) {
        std::snprintf(buf, sizeof buf, "%-7s %-14s", c.tf.c_str(), integrator_name(c.integrator));
        s += buf;
        for (double e : c.errors) {
            std::snprintf(buf, sizeof buf, " %10.3e", e);
            s += buf;
        }
        std::snprintf(buf, sizeof buf, "   %5.2f  %4.1f+-%.2f  %s\n", c.observed, c.expected, c.tolerance,
                      c.passed ? "ok" : "FAILED");
        s += buf;
    }
    return s;
}

}  // namespace mvr
