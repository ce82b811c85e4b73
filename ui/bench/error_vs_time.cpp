#include "ui/bench/error_vs_time.h"
#include "ui/bench/measure.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <ostream>
#include <sstream>

#include "plugin/base/error.h"
#include "ui/bench/plot.h"
#include "ui/scene/scene.h"

namespace mvr {

void mark_pareto_front(std::vector<EvtRow>& rows, double tol) {
    for (auto& a : rows) {
        a.on_front = true;
        for (const auto& b : rows) {
            if (&a == &b) continue;
            bool better_error = b.error.rmse <= a.error.rmse * (1.0 + kSameError);
            bool clearly_faster = b.ms < a.ms * (1.0 - tol);
            bool strictly_better_error = b.error.rmse < a.error.rmse * (1.0 - kSameError);
            bool no_slower = b.ms <= a.ms * (1.0 + tol);
            if ((better_error && clearly_faster) || (strictly_better_error && no_slower && b.ms < a.ms)) {
                a.on_front = false;
                break;
            }
        }
    }
}

EvtReport run_error_vs_time(const EvtOptions& o, std::ostream& log) {
    EvtReport rep;
    SceneDesc d = load_scene_desc(o.scene);
    d.render.width = o.width;
    d.render.height = o.height;
    Scene s = build_scene(d);
    rep.scene = o.scene;
    if (s.plan.volumes.empty()) fail(o.scene + ": nothing to render");
    Vec3 sp = s.ct ? s.ct->spacing() : Vec3{1, 1, 1};
    const double voxel = std::min({sp.x, sp.y, sp.z});
    const RenderSettings def = s.plan.settings;  // the scene's defaults
    RenderSettings rs = def;
    ReferenceSettings ref_opts;
    ref_opts.refine = o.reference_refine;
    // The reference steps refine times finer than the finest setting of the sweep.
    std::vector<double> ds_list = o.quick ? std::vector<double>{0.5, 1.0} : std::vector<double>{0.25, 0.5, 1.0, 2.0};
    std::vector<int> k_list = o.quick ? std::vector<int>{def.subspace_length} : std::vector<int>{16, 32, 64};
    rs.sample_distance = ds_list.front() * voxel;
    log << "reference: double precision, step " << rs.sample_distance / ref_opts.refine << " mm ...\n";
    Image ref = render_reference(s.plan.volumes, s.camera, rs, ref_opts);
    auto run = [&](double dsv, int k, Interpolation interp, bool dbl) {
        EvtRow r;
        r.ds_voxels = dsv;
        r.k = k;
        r.interpolation = interp == Interpolation::Linear ? "linear" : "nearest";
        r.precision = dbl ? "double" : "float";
        char name[160];
        std::snprintf(name, sizeof name, "ds %.3g vox, K %d, %s, %s", dsv, k, r.interpolation.c_str(), r.precision.c_str());
        r.name = name;
        RenderSettings st = def;
        st.sample_distance = dsv * voxel;
        st.subspace_length = k;
        std::vector<RenderVolume> vols = s.plan.volumes;
        for (auto& v : vols) v.interpolation = interp;
        std::vector<double> ms;
        Image im;
        FrameBuffer fb;  // the float kernel's renders go to one kept image, as in the cube bench
        for (int i = 0; i < o.repeats; ++i) {
            auto t0 = std::chrono::steady_clock::now();
            if (dbl) {
                ReferenceSettings one;
                one.refine = 1;
                one.early_termination = true;
                im = render_reference(vols, s.camera, st, one);
            } else {
                render_cpu(fb, vols, s.camera, st);
            }
            ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        }
        if (!dbl) im = fb.image();
        r.ms = median(ms);
        r.error = image_error(im, ref);
        r.is_default = !dbl && interp == Interpolation::Linear && k == def.subspace_length &&
                       std::fabs(dsv * voxel - def.sample_distance) < 1e-9 * voxel;
        char buf[256];
        std::snprintf(buf, sizeof buf, "  %-40s %9.2f ms  rmse %.5f  max %.4f  psnr %.1f%s\n", r.name.c_str(),
                      r.ms, r.error.rmse, r.error.max_abs, r.error.psnr, r.is_default ? "  (default)" : "");
        log << buf << std::flush;
        rep.rows.push_back(r);
    };
    const double def_dsv = def.sample_distance / voxel;
    if (std::find_if(ds_list.begin(), ds_list.end(), [&](double x) { return std::fabs(x - def_dsv) < 1e-9; }) == ds_list.end())
        ds_list.push_back(def_dsv);
    if (std::find(k_list.begin(), k_list.end(), def.subspace_length) == k_list.end()) k_list.push_back(def.subspace_length);
    for (double dsv : ds_list)
        for (int k : k_list) run(dsv, k, Interpolation::Linear, false);
    for (double dsv : ds_list) run(dsv, def.subspace_length, Interpolation::Nearest, false);
    if (!o.quick)
        for (double dsv : ds_list) run(dsv, def.subspace_length, Interpolation::Linear, true);
    mark_pareto_front(rep.rows);
    return rep;
}

std::string EvtReport::table() const {
    std::ostringstream out;
    out << "error against run time: " << scene << "\n";
    bool default_on_front = false;
    for (const auto& r : rows) {
        char buf[256];
        std::snprintf(buf, sizeof buf, "  %-40s %9.2f ms  rmse %.5f  max %.4f  psnr %5.1f  %s%s\n", r.name.c_str(), r.ms,
                      r.error.rmse, r.error.max_abs, r.error.psnr, r.on_front ? "front" : "     ",
                      r.is_default ? "  <- default" : "");
        out << buf;
        if (r.is_default && r.on_front) default_on_front = true;
    }
    out << (default_on_front ? "the default settings lie on the Pareto front (20% time tolerance)\n"
                             : "the default settings are NOT on the Pareto front\n");
    return out.str();
}

void write_evt_csv(const EvtReport& r, const std::string& path) {
    std::ofstream out(path);
    if (!out) fail(path + ": cannot write");
    out << "scene,setting,ds_voxels,k,interpolation,precision,ms,rmse,max_abs,psnr,default,pareto\n";
    for (const auto& x : r.rows) {
        char buf[512];
        std::snprintf(buf, sizeof buf, "%s,\"%s\",%g,%d,%s,%s,%.4f,%.6g,%.6g,%.3f,%d,%d\n", r.scene.c_str(),
                      x.name.c_str(), x.ds_voxels, x.k, x.interpolation.c_str(), x.precision.c_str(), x.ms,
                      x.error.rmse, x.error.max_abs, x.error.psnr, x.is_default ? 1 : 0, x.on_front ? 1 : 0);
        out << buf;
    }
}

void plot_evt(const EvtReport& r, const std::string& path) {
    Plot p;
    p.title = "error against run time: " + r.scene + " (Pareto front dashed, default marked)";
    p.xlabel = "render time (ms, log)";
    p.ylabel = "RMSE vs reference (log)";
    p.log_x = p.log_y = true;
    PlotSeries lin{"linear, float", {200, 40, 40}, {}, false, true};
    PlotSeries near{"nearest, float", {40, 120, 200}, {}, false, true};
    PlotSeries dbl{"linear, double", {120, 120, 120}, {}, false, true};
    PlotSeries front{"Pareto front", {0, 0, 0}, {}, true, false, true};
    PlotSeries def{"default", {240, 160, 0}, {}, false, true};
    std::vector<std::pair<double, double>> f;
    for (const auto& x : r.rows) {
        auto pt = std::make_pair(x.ms, std::max(x.error.rmse, 1e-7));
        (x.precision == "double" ? dbl : x.interpolation == "nearest" ? near : lin).points.push_back(pt);
        if (x.on_front) f.push_back(pt);
        if (x.is_default) def.points.push_back(pt);
    }
    std::sort(f.begin(), f.end());
    front.points = f;
    p.series = {lin, near, dbl, front, def};
    write_plot(p, path);
}

}  // namespace mvr
