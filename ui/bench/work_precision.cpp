#include "ui/bench/work_precision.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <ostream>
#include <sstream>
#include <thread>

#include "plugin/base/error.h"
#include "ui/bench/error_vs_time.h"
#include "ui/bench/measure.h"
#include "ui/bench/plot.h"
#include "ui/scene/scene.h"
#include "ui/scene/stability.h"

namespace mvr {

namespace {

using Clock = std::chrono::steady_clock;

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

std::string fmt(const char* f, double x) {
    char buf[64];
    std::snprintf(buf, sizeof buf, f, x);
    return buf;
}

// A scene of the diagrams with everything needed to render it and its reference.
struct Built {
    WpScene info;
    std::vector<RenderVolume> volumes;
    Camera camera;
    RenderSettings settings;  // the default step, the bench's size, no early termination
    Image reference;
};

// The closed form of a stability case at another image size, where it is one colour.
bool tiled_closed_form(const StabilityCase& c, int w, int h, Image* out) {
    if (!c.closed_form) return false;
    Image small = c.closed_form();
    if (small.pixel_count() == 0) return false;
    const float* p0 = small.pixel(0, 0);
    for (size_t p = 0; p < small.pixel_count(); ++p)
        for (int q = 0; q < 4; ++q)
            if (!(small.rgba[p * 4 + q] == p0[q])) return false;  // NaN or not uniform
    *out = Image(w, h);
    for (size_t p = 0; p < out->pixel_count(); ++p) std::copy(p0, p0 + 4, &out->rgba[p * 4]);
    return true;
}

// The reference at ds_ref = finest / refine, and an estimate of its own error: its max abs
// difference to the reference at twice that step (the whole error of the finer one for a
// first-order method, three times it for a second-order one).
void make_reference(Built& b, double finest, int refine, std::ostream& log) {
    RenderSettings st = b.settings;
    st.sample_distance = finest;
    ReferenceSettings fine;
    fine.refine = refine;
    ReferenceSettings half;
    half.refine = std::max(1, refine / 2);
    auto t0 = Clock::now();
    b.reference = render_reference(b.volumes, b.camera, st, fine);
    b.info.reference_seconds = since(t0);
    Image coarse = render_reference(b.volumes, b.camera, st, half);
    b.info.reference_ds = finest / refine;
    const ImageError e = image_error(coarse, b.reference);
    b.info.reference_error = e.max_abs;
    b.info.reference_rmse = e.rmse;
    char buf[200];
    std::snprintf(buf, sizeof buf, "double-precision reference, ds %.4g mm (finest step / %d)",
                  b.info.reference_ds, refine);
    b.info.reference = buf;
    log << "  " << b.info.name << ": " << buf << ", " << fmt("%.1f", b.info.reference_seconds)
        << " s, its error <= " << fmt("%.2e", b.info.reference_error) << " max, "
        << fmt("%.2e", b.info.reference_rmse) << " rmse (vs ds_ref x 2)\n"
        << std::flush;
}

}  // namespace

std::string WpRow::setting() const {
    char buf[64];
    if (integrator == Integrator::Adaptive)
        std::snprintf(buf, sizeof buf, "tol=%.0e", tolerance);
    else
        std::snprintf(buf, sizeof buf, "ds=%.4g", ds);
    return buf;
}

double PreComparison::error_ratio() const { return rmse_pre > 0 ? rmse_exp / rmse_pre : INFINITY; }
double PreComparison::cost_ratio() const { return t_exp > 0 ? t_pre / t_exp : INFINITY; }
bool PreComparison::met() const { return error_ratio() >= 10.0 && cost_ratio() < 1.5; }

std::string PreComparison::verdict() const {
    char buf[256];
    const double e = error_ratio(), c = cost_ratio();
    if (met()) {
        std::snprintf(buf, sizeof buf, "met: error %.3gx lower at %.2fx the cost", e, c);
        return buf;
    }
    std::string s = "NOT met:";
    if (e < 10.0) {
        std::snprintf(buf, sizeof buf, " error only %.3gx lower (%.0f%% short of 10x)", e, 100.0 * (1 - e / 10.0));
        s += buf;
    } else {
        std::snprintf(buf, sizeof buf, " error %.3gx lower (ok)", e);
        s += buf;
    }
    if (c >= 1.5) {
        std::snprintf(buf, sizeof buf, ", cost %.2fx (%.0f%% over 1.5x)", c, 100.0 * (c / 1.5 - 1));
        s += buf;
    } else {
        std::snprintf(buf, sizeof buf, ", cost %.2fx (ok)", c);
        s += buf;
    }
    return s;
}

WpReport run_work_precision(const WpOptions& o, std::ostream& log) {
    const auto t_start = Clock::now();
    WpReport rep;
    rep.threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    auto wanted = [&](const std::string& n) {
        return o.only.empty() || std::find(o.only.begin(), o.only.end(), n) != o.only.end();
    };
    const std::vector<double> factors = o.quick ? std::vector<double>{4, 2, 1, 0.5}
                                                : std::vector<double>{4, 2, 1, 0.5, 0.25};
    const std::vector<double> tolerances = o.quick ? std::vector<double>{1e-1, 1e-2, 1e-3}
                                                   : std::vector<double>{1e-1, 1e-2, 1e-3, 1e-4};
    const double finest = factors.back();
    const int W = o.width, H = o.height;

    log << "work-precision: building scenes and references (" << W << "x" << H << ")\n" << std::flush;
    std::vector<Built> scenes;
    // Stability cases: the step TF (closed form) and two with a non-trivial integral.
    {
        std::vector<StabilityCase> suite = stability_suite(false);
        for (const char* name : {"step_tf", "camera_inside", "anisotropic_spacing"}) {
            if (!wanted(name)) continue;
            auto it = std::find_if(suite.begin(), suite.end(), [&](const StabilityCase& c) { return c.name == name; });
            if (it == suite.end()) fail(std::string("work-precision: no stability case ") + name);
            Built b;
            b.info.name = name;
            b.info.kind = "stability";
            b.volumes = it->volumes;
            b.camera = it->camera;
            b.settings = it->settings;
            b.settings.width = W, b.settings.height = H;
            b.settings.termination = 1.0;
            b.settings.threads = 0;
            b.info.default_ds = b.settings.sample_distance;
            if (tiled_closed_form(*it, W, H, &b.reference)) {
                b.info.reference = "closed form (" + it->expectation + ")";
                log << "  " << name << ": " << b.info.reference << "\n";
            } else {
                make_reference(b, finest * b.info.default_ds, 16, log);
            }
            scenes.push_back(std::move(b));
        }
    }
    // The convergence scenes (12x12x48 float volume, parallel view, 48 voxels along every
    // ray): smaller images, since the step TF needs a reference 1024x finer than the finest.
    for (bool step : {false, true}) {
        std::string name = step ? "convergence_step" : "convergence_smooth";
        if (!wanted(name)) continue;
        Built b;
        b.info.name = name;
        b.info.kind = "convergence";
        b.volumes = convergence_scene(step, &b.camera);
        const int cw = o.quick ? 12 : 32;
        b.settings.width = b.settings.height = cw;
        b.settings.termination = 1.0;
        b.settings.threads = 0;
        b.settings.sample_distance = 0.5;
        b.info.default_ds = 0.5;
        make_reference(b, finest * b.info.default_ds, step ? (o.quick ? 256 : 512) : 32, log);
        scenes.push_back(std::move(b));
    }
    // Sample configs: the default phantom and the overlapped and exploded tissue volumes.
    for (const char* cfg : {"default", "overlapped", "exploded"}) {
        if (!wanted(cfg)) continue;
        std::string path = std::string(cfg) == "default" ? "default" : o.configs_dir + "/" + cfg + ".json";
        SceneDesc d = load_scene_desc(path);
        d.render.width = W;
        d.render.height = H;
        Scene s = build_scene(d);
        if (s.plan.volumes.empty()) fail(path + ": nothing to render");
        Built b;
        b.info.name = cfg;
        b.info.kind = "config";
        b.volumes = s.plan.volumes;
        b.camera = s.camera;
        b.settings = s.plan.settings;
        b.settings.width = W, b.settings.height = H;
        b.settings.termination = 1.0;
        b.settings.threads = 0;
        b.settings.integrator = Integrator::Exponential;
        for (auto& v : b.volumes) v.preintegrated = false;  // the integrator decides
        b.info.default_ds = b.settings.sample_distance;
        // Affordable: the double path at 1/8 of the finest step (1/32 of the default; quick:
        // 1/16 of it).
        make_reference(b, finest * b.info.default_ds, 8, log);
        scenes.push_back(std::move(b));
    }

    std::string simd;
    for (auto& b : scenes) {
        b.info.width = b.settings.width;
        b.info.height = b.settings.height;
        log << b.info.name << " (" << b.info.width << "x" << b.info.height << ", default ds "
            << b.info.default_ds << " mm):\n" << std::flush;
        auto run = [&](Integrator in, double factor, double tol) {
            WpRow r;
            r.scene = b.info.name;
            r.integrator = in;
            r.factor = in == Integrator::Adaptive ? 0 : factor;
            r.ds = b.info.default_ds * (in == Integrator::Adaptive ? 1.0 : factor);
            r.tolerance = in == Integrator::Adaptive ? tol : 0;
            RenderSettings st = b.settings;
            st.integrator = in;
            st.sample_distance = r.ds;
            if (in == Integrator::Adaptive) st.tolerance = tol;
            RenderStats stats;
            auto t0 = Clock::now();
            Image im = render_cpu(b.volumes, b.camera, st, &stats);
            r.first_seconds = since(t0);
            double total = r.first_seconds;
            std::vector<double> times;
            const int n = o.quick ? 1 : std::max(1, o.repeats);
            for (int i = 0; i < n; ++i) {
                if (i >= 3 && total > 3.0) break;  // slow settings: three are enough
                t0 = Clock::now();
                im = render_cpu(b.volumes, b.camera, st, &stats);
                times.push_back(since(t0));
                total += times.back();
            }
            r.seconds = median(times);
            r.repeats = static_cast<int>(times.size());
            r.samples = stats.samples;
            r.error = image_error(im, b.reference);
            if (simd.empty() && in == Integrator::Exponential) simd = stats.simd;
            char buf[256];
            std::snprintf(buf, sizeof buf, "  %-14s %-10s %10.3f ms (cold %9.3f)  rmse %.3e  max %.3e  samples %llu\n",
                          integrator_name(in), r.setting().c_str(), r.seconds * 1e3, r.first_seconds * 1e3,
                          r.error.rmse, r.error.max_abs, static_cast<unsigned long long>(r.samples));
            log << buf << std::flush;
            rep.rows.push_back(r);
        };
        for (Integrator in : {Integrator::Exponential, Integrator::Trapezoid, Integrator::Preintegrated})
            for (double f : factors) run(in, f, 0);
        for (double tol : tolerances) run(Integrator::Adaptive, 1, tol);
        rep.scenes.push_back(b.info);
    }
    // The Pareto front of each scene over all its rows.
    for (const auto& sc : rep.scenes) {
        std::vector<EvtRow> ev;
        std::vector<WpRow*> mine;
        for (auto& r : rep.rows)
            if (r.scene == sc.name) {
                EvtRow e;
                e.ms = r.seconds * 1e3;
                e.error = r.error;
                ev.push_back(e);
                mine.push_back(&r);
            }
        mark_pareto_front(ev, 0.2);
        for (size_t i = 0; i < ev.size(); ++i) mine[i]->on_front = ev[i].on_front;
    }
    // Pre-integration against exponential at the default step and 2x / 4x coarser.
    for (const auto& sc : rep.scenes) {
        if (sc.name != "step_tf" && sc.name != "convergence_step" && sc.kind != "config") continue;
        for (double f : {1.0, 2.0, 4.0}) {
            const WpRow *e = nullptr, *p = nullptr;
            for (const auto& r : rep.rows)
                if (r.scene == sc.name && r.factor == f) {
                    if (r.integrator == Integrator::Exponential) e = &r;
                    if (r.integrator == Integrator::Preintegrated) p = &r;
                }
            if (!e || !p) continue;
            PreComparison c;
            c.scene = sc.name;
            c.factor = f;
            c.ds = e->ds;
            c.rmse_exp = e->error.rmse, c.rmse_pre = p->error.rmse;
            c.max_exp = e->error.max_abs, c.max_pre = p->error.max_abs;
            c.t_exp = e->seconds, c.t_pre = p->seconds;
            c.t_exp_cold = e->first_seconds, c.t_pre_cold = p->first_seconds;
            rep.pre.push_back(c);
        }
    }
    if (o.convergence) {
        log << "convergence (measure_convergence, 8x8 scenes) ...\n" << std::flush;
        rep.convergence = measure_convergence();
        rep.adaptive_8x8 = measure_adaptive(tolerances);
    }
    rep.machine = cpu_name() + ", " + std::to_string(rep.threads) + " hardware threads (all used), CPU kernel " +
                  (simd.empty() ? std::string("?") : simd);
    rep.seconds = since(t_start);
    return rep;
}

std::string WpReport::table() const {
    std::ostringstream out;
    out << "work-precision (CPU backend; " << machine << "; no early termination)\n";
    for (const auto& sc : scenes) {
        out << "\n" << sc.name << " (" << sc.kind << ", " << sc.width << "x" << sc.height << ", default ds "
            << sc.default_ds << " mm; reference: " << sc.reference;
        if (sc.reference_ds > 0)
            out << ", its own error <= " << fmt("%.1e", sc.reference_error) << " max, "
                << fmt("%.1e", sc.reference_rmse) << " rmse";
        out << ")\n";
        char buf[256];
        std::snprintf(buf, sizeof buf, "  %-14s %-10s %11s %11s %11s %11s %12s  %s\n", "integrator", "setting", "ms",
                      "cold ms", "rmse", "max_abs", "samples", "front");
        out << buf;
        for (const auto& r : rows) {
            if (r.scene != sc.name) continue;
            std::snprintf(buf, sizeof buf, "  %-14s %-10s %11.3f %11.3f %11.3e %11.3e %12llu  %s\n",
                          integrator_name(r.integrator), r.setting().c_str(), r.seconds * 1e3,
                          r.first_seconds * 1e3, r.error.rmse, r.error.max_abs,
                          static_cast<unsigned long long>(r.samples), r.on_front ? "*" : "");
            out << buf;
        }
    }
    return out.str();
}

std::string WpReport::summary() const {
    // For each scene and error level: the integrator reaching it fastest, with its time.
    const std::vector<double> levels = {1e-2, 1e-3, 1e-4, 1e-5};
    std::ostringstream out;
    out << "fastest integrator to reach an RMSE level (warm median ms; '-': none of the settings does)\n";
    char buf[256];
    std::snprintf(buf, sizeof buf, "%-20s", "scene");
    out << buf;
    for (double l : levels) {
        std::snprintf(buf, sizeof buf, " | %-22s", ("rmse <= " + fmt("%.0e", l)).c_str());
        out << buf;
    }
    out << " | on the Pareto front (exp/trap/pre/adapt)\n";
    for (const auto& sc : scenes) {
        std::snprintf(buf, sizeof buf, "%-20s", sc.name.c_str());
        out << buf;
        for (double l : levels) {
            const WpRow* best = nullptr;
            for (const auto& r : rows)
                if (r.scene == sc.name && r.error.rmse <= l && (!best || r.seconds < best->seconds)) best = &r;
            std::string cell = "-";
            if (best)
                cell = std::string(integrator_name(best->integrator)) + " " + best->setting() + " " +
                       fmt("%.3g", best->seconds * 1e3);
            std::snprintf(buf, sizeof buf, " | %-22s", cell.c_str());
            out << buf;
        }
        int n[4] = {0, 0, 0, 0};
        for (const auto& r : rows)
            if (r.scene == sc.name && r.on_front) ++n[static_cast<int>(r.integrator)];
        // enum order: Exponential, Preintegrated, Trapezoid, Adaptive
        std::snprintf(buf, sizeof buf, " | %d/%d/%d/%d\n", n[0], n[2], n[1], n[3]);
        out << buf;
    }
    return out.str();
}

std::string WpReport::pre_table() const {
    std::ostringstream out;
    out << "pre-integration against exponential (target: >= 10x lower RMSE at < 1.5x the cost; warm medians,"
           " cold = first render incl. the table)\n";
    char buf[400];
    std::snprintf(buf, sizeof buf, "%-18s %5s %7s | %10s %10s %8s | %9s %9s %6s | %9s %9s | %s\n", "scene", "x def",
                  "ds mm", "rmse exp", "rmse pre", "ratio", "ms exp", "ms pre", "cost", "cold exp", "cold pre",
                  "verdict");
    out << buf;
    for (const auto& c : pre) {
        std::snprintf(buf, sizeof buf, "%-18s %5g %7.4g | %10.3e %10.3e %7.3gx | %9.3f %9.3f %5.2fx | %9.3f %9.3f | %s\n",
                      c.scene.c_str(), c.factor, c.ds, c.rmse_exp, c.rmse_pre, c.error_ratio(), c.t_exp * 1e3,
                      c.t_pre * 1e3, c.cost_ratio(), c.t_exp_cold * 1e3, c.t_pre_cold * 1e3, c.verdict().c_str());
        out << buf;
    }
    return out.str();
}

std::string WpReport::tolerance_table() const {
    std::ostringstream out;
    out << "adaptive: requested tolerance (max abs error per pixel) against the measured error\n";
    char buf[256];
    std::snprintf(buf, sizeof buf, "%-20s %9s %11s %11s %9s %12s %10s  %s\n", "scene", "tolerance", "max_abs", "rmse",
                  "max/tol", "samples", "ms", "reference error");
    out << buf;
    for (const auto& sc : scenes)
        for (const auto& r : rows) {
            if (r.scene != sc.name || r.integrator != Integrator::Adaptive) continue;
            std::snprintf(buf, sizeof buf, "%-20s %9.0e %11.3e %11.3e %9.3g %12llu %10.3f  %s\n", sc.name.c_str(),
                          r.tolerance, r.error.max_abs, r.error.rmse, r.error.max_abs / r.tolerance,
                          static_cast<unsigned long long>(r.samples), r.seconds * 1e3,
                          sc.reference_ds > 0 ? fmt("%.1e", sc.reference_error).c_str() : "closed form");
            out << buf;
        }
    return out.str();
}

std::string WpReport::markdown() const {
    std::ostringstream out;
    out << "Measured on: " << machine << ". Whole run: " << fmt("%.0f", seconds) << " s.\n\n";
    out << "### Scenes\n\n| scene | kind | image | default ds (mm) | reference | reference's own error (max abs / RMSE) |\n"
           "|---|---|---|---|---|---|\n";
    for (const auto& s : scenes)
        out << "| `" << s.name << "` | " << s.kind << " | " << s.width << "x" << s.height << " | " << s.default_ds
            << " | " << s.reference << " | "
            << (s.reference_ds > 0 ? "<= " + fmt("%.1e", s.reference_error) + " / " + fmt("%.1e", s.reference_rmse)
                                   : std::string("exact")) << " |\n";
    out << "\n### Pre-integration\n\n```\n" << pre_table() << "```\n";
    out << "\n### Work-precision summary\n\n```\n" << summary() << "```\n";
    out << "\n### Adaptive tolerance\n\n```\n" << tolerance_table() << "```\n";
    if (!adaptive_8x8.empty()) out << "\nmeasure_adaptive() (8x8 convergence scenes):\n\n```\n" << adaptive_table(adaptive_8x8) << "```\n";
    if (!convergence.empty())
        out << "\n### Convergence (measure_convergence, 8x8)\n\n```\n" << convergence_table(convergence) << "```\n";
    out << "\n### All rows\n\n```\n" << table() << "```\n";
    return out.str();
}

namespace {

std::array<int, 3> colour_of(Integrator in) {
    switch (in) {
        case Integrator::Exponential: return {200, 40, 40};
        case Integrator::Trapezoid: return {40, 100, 200};
        case Integrator::Preintegrated: return {30, 150, 60};
        case Integrator::Adaptive: return {230, 140, 0};
    }
    return {0, 0, 0};
}

}  // namespace

std::vector<std::string> write_work_precision(const WpReport& r, const WpOptions& o) {
    namespace fs = std::filesystem;
    const std::string fig = o.figures_dir.empty() ? o.out_dir : o.figures_dir;
    fs::create_directories(o.out_dir);
    fs::create_directories(fig);
    std::vector<std::string> pngs;
    {
        std::ofstream out(o.out_dir + "/work_precision.csv");
        if (!out) fail(o.out_dir + "/work_precision.csv: cannot write");
        out << "scene,integrator,setting,seconds,rmse,max_abs,samples,ds_mm,tolerance,first_seconds,repeats,pareto\n";
        for (const auto& x : r.rows) {
            char buf[512];
            std::snprintf(buf, sizeof buf, "%s,%s,%s,%.6g,%.6g,%.6g,%llu,%.6g,%.3g,%.6g,%d,%d\n", x.scene.c_str(),
                          integrator_name(x.integrator), x.setting().c_str(), x.seconds, x.error.rmse,
                          x.error.max_abs, static_cast<unsigned long long>(x.samples), x.ds, x.tolerance,
                          x.first_seconds, x.repeats, x.on_front ? 1 : 0);
            out << buf;
        }
    }
    {
        std::ofstream out(o.out_dir + "/preintegration.csv");
        if (!out) fail(o.out_dir + "/preintegration.csv: cannot write");
        out << "scene,factor,ds_mm,rmse_exponential,rmse_preintegrated,max_exponential,max_preintegrated,"
               "seconds_exponential,seconds_preintegrated,cold_exponential,cold_preintegrated,error_ratio,cost_ratio,met\n";
        for (const auto& c : r.pre) {
            char buf[512];
            std::snprintf(buf, sizeof buf, "%s,%g,%g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.4g,%.4g,%d\n",
                          c.scene.c_str(), c.factor, c.ds, c.rmse_exp, c.rmse_pre, c.max_exp, c.max_pre, c.t_exp,
                          c.t_pre, c.t_exp_cold, c.t_pre_cold, c.error_ratio(), c.cost_ratio(), c.met() ? 1 : 0);
            out << buf;
        }
    }
    std::ofstream(o.out_dir + "/work_precision.md") << r.markdown();
    std::ofstream(o.out_dir + "/work_precision.txt")
        << r.table() << "\n" << r.summary() << "\n" << r.pre_table() << "\n" << r.tolerance_table();

    // One diagram per scene: time against RMSE, one curve per integrator.
    for (const auto& sc : r.scenes) {
        Plot p;
        p.title = "work-precision: " + sc.name + " (" + std::to_string(sc.width) + "x" + std::to_string(sc.height) +
                  ", " + std::to_string(r.threads) + " threads)";
        p.xlabel = "render time (ms, log; median)";
        p.ylabel = "RMSE vs reference (log)";
        p.log_x = p.log_y = true;
        double xlo = INFINITY, xhi = 0;
        std::vector<std::pair<double, double>> front;
        for (Integrator in : {Integrator::Exponential, Integrator::Trapezoid, Integrator::Preintegrated,
                              Integrator::Adaptive}) {
            PlotSeries s;
            s.name = integrator_name(in);
            s.rgb = colour_of(in);
            for (const auto& x : r.rows) {
                if (x.scene != sc.name || x.integrator != in) continue;
                auto pt = std::make_pair(x.seconds * 1e3, std::max(x.error.rmse, 1e-7));
                s.points.push_back(pt);
                xlo = std::min(xlo, pt.first), xhi = std::max(xhi, pt.first);
                if (x.on_front) front.push_back(pt);
            }
            // In the order of the setting (coarse to fine), not of the time: timings are noisy.
            p.series.push_back(s);
        }
        std::sort(front.begin(), front.end());
        p.series.push_back(PlotSeries{"Pareto front", {0, 0, 0}, front, true, false, true});
        if (sc.reference_ds > 0 && sc.reference_rmse > 0 && xhi > 0)
            p.series.push_back(PlotSeries{"ref. own RMSE", {150, 150, 150},
                                          {{xlo, sc.reference_rmse}, {xhi, sc.reference_rmse}}, true, false, true});
        std::string path = fig + "/wp_" + sc.name + ".png";
        write_plot(p, path);
        pngs.push_back(path);
    }
    // Adaptive: requested tolerance against measured max error, with y = x.
    {
        Plot p;
        p.title = "adaptive integrator: measured max error against the requested tolerance";
        p.xlabel = "requested tolerance (log)";
        p.ylabel = "max abs error vs reference (log)";
        p.log_x = p.log_y = true;
        const std::array<int, 3> palette[] = {{200, 40, 40},  {40, 100, 200}, {30, 150, 60},  {230, 140, 0},
                                              {140, 60, 170}, {0, 160, 170},  {120, 90, 40},  {220, 80, 160}};
        double lo = INFINITY, hi = 0;
        size_t i = 0;
        for (const auto& sc : r.scenes) {
            PlotSeries s;
            s.name = sc.name;
            s.rgb = palette[i++ % 8];
            for (const auto& x : r.rows)
                if (x.scene == sc.name && x.integrator == Integrator::Adaptive) {
                    s.points.push_back({x.tolerance, std::max(x.error.max_abs, 1e-7)});
                    lo = std::min(lo, x.tolerance), hi = std::max(hi, x.tolerance);
                }
            std::sort(s.points.begin(), s.points.end());
            if (!s.points.empty()) p.series.push_back(s);
        }
        if (hi > 0) p.series.push_back(PlotSeries{"y = x", {0, 0, 0}, {{lo, lo}, {hi, hi}}, true, false, true});
        std::string path = fig + "/wp_tolerance.png";
        write_plot(p, path);
        pngs.push_back(path);
    }
    // Convergence: error against step, the six curves, observed orders in the legend.
    if (!r.convergence.empty()) {
        Plot p;
        p.title = "convergence: max abs error against the step (8x8, dashed: step TF)";
        p.xlabel = "step ds (voxels, log)";
        p.ylabel = "max abs error (log)";
        p.log_x = p.log_y = true;
        for (const auto& c : r.convergence) {
            PlotSeries s;
            const char* shortname = c.integrator == Integrator::Exponential   ? "exp"
                                    : c.integrator == Integrator::Trapezoid   ? "trap"
                                    : c.integrator == Integrator::Preintegrated ? "pre"
                                                                                : "adapt";
            char buf[64];
            std::snprintf(buf, sizeof buf, "%s %s p=%.2f", c.tf.c_str(), shortname, c.observed);
            s.name = buf;
            s.rgb = colour_of(c.integrator);
            s.dashed = c.tf == "step";
            for (size_t k = 0; k < c.steps.size(); ++k) s.points.push_back({c.steps[k], std::max(c.errors[k], 1e-9)});
            std::sort(s.points.begin(), s.points.end());
            p.series.push_back(s);
        }
        std::string path = fig + "/wp_convergence.png";
        write_plot(p, path);
        pngs.push_back(path);
    }
    return pngs;
}

}  // namespace mvr
