#include "ui/bench/bench.h"

#include <vtkCamera.h>
#include <vtkGPUVolumeRayCastMapper.h>
#include <vtkImageData.h>
#include <vtkMatrix4x4.h>
#include <vtkMultiVolume.h>
#include <vtkNew.h>
#include <vtkOpenGLRenderWindow.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkVolume.h>
#include <vtkVolumeProperty.h>
#include <vtkWindowToImageFilter.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <ostream>
#include <sstream>
#include <thread>

#include "plugin/base/error.h"
#include "plugin/vtk/vtkMvrSubspaceMapper.h"
#include "plugin/vtk/vtk_convert.h"
#include "plugin/vtk/vtk_scene.h"
#include "ui/bench/measure.h"
#include "ui/bench/plot.h"
#include "ui/bench/vtk_rig.h"
#include "ui/scene/builders.h"

namespace mvr {

namespace {

using Clock = std::chrono::steady_clock;

// Median frame time of a VTK window over `frames` frames with the camera moving.
void time_frames(VtkRig& rig, const Camera& base, int frames, BenchRow& r) {
    r.median_ms = median(time_vtk_frames(rig, base, frames));
    r.fps = 1e3 / r.median_ms;
}

struct Config {
    int count;
    double gap;
    int k;
    std::string experiment;
};

// Untimed CPU frames before each round of timed ones: the camera held where the turn starts
// for at least kWarmMs of frames, then kWarmFrames frames turning towards the first timed one.
// After the throughput measurement (another 1 MB grid, its own image) a small scene's frames
// reach their steady time only after a few milliseconds of frames (each refills its part of
// both cores' caches): at three cubes 8 apart the 4th to 6th frames still took 1.1-1.2 times
// the steady time, where a frame that takes milliseconds is steady by its 3rd.
constexpr int kWarmFrames = 3;
constexpr double kWarmMs = 5.0;

// Samples per second of the CPU kernel on long rays: one cube seen head-on along x by a
// parallel camera, a faint constant opacity so no ray terminates. The machine's speed drifts
// over minutes, so the bench measures it again next to each placement's CPU frames.
struct Throughput {
    CubesScene cs;
    Camera cam;
    RenderSettings st;
    std::vector<double> all;  // every measurement of the run
    FrameBuffer fb;
    Throughput(int size, int threads_hint) {
        CubesDesc d;
        d.count = 1;
        d.size = size;
        cs = make_cubes(d);
        cs.volumes[0].tf.opacity = {{0, 0.001}, {1, 0.001}};
        double c = (size - 1) / 2.0;
        cam.focal_point = {c, c, c};
        cam.position = {-10.0 * size, c, c};
        cam.view_up = {0, 0, 1};
        cam.parallel = true;
        cam.parallel_scale = 0.49 * (size - 1);
        st.width = st.height = 256;
        st.sample_distance = 1.0;
        st.threads = threads_hint;
    }
    // The median of n renders (after an untimed one); kept in `all`.
    double measure(int n, std::string* simd = nullptr) {
        render_cpu(fb, cs.volumes, cam, st);
        std::vector<double> rates;
        for (int i = 0; i < n; ++i) {
            RenderStats s;
            render_cpu(fb, cs.volumes, cam, st, &s);
            rates.push_back(s.samples / std::max(1e-9, s.seconds));
            if (simd) *simd = s.simd;
        }
        const double r = median(rates);
        all.push_back(r);
        return r;
    }
};

}  // namespace

bool BenchOptions::runs(const std::string& b) const {
    if (b != "mvr-cpu" && !vtk) return false;
    return backends.empty() || std::find(backends.begin(), backends.end(), b) != backends.end();
}

BenchReport run_bench(const BenchOptions& o, std::ostream& log) {
    BenchReport rep;
    std::vector<Config> configs;
    for (int n : o.counts)
        for (double g : o.gaps) configs.push_back({n, g, o.default_k, "distance"});
    for (int k : o.ks) configs.push_back({2, 0.0, k, "k-sweep"});

    std::string simd;
    Throughput throughput(std::min(o.cube_size, 128), 0);
    rep.kernel_throughput = throughput.measure(5, &simd);
    std::unique_ptr<VtkRig> probe;
    std::string gl = "no GL (VTK part skipped)";
    if (o.vtk) {
        probe = std::make_unique<VtkRig>(64, 64);
        probe->win->Render();
        gl = probe->renderer();
    }
    char buf[512];
    std::snprintf(buf, sizeof buf, "%s, %u hardware threads, CPU kernel instruction set %s; GL: %s",
                  cpu_name().c_str(), std::thread::hardware_concurrency(), simd.c_str(), gl.c_str());
    rep.machine = buf;
    log << "machine: " << rep.machine << "\n";
    log << "mvr-cpu kernel throughput on long rays: " << rep.kernel_throughput / 1e6 << " M samples/s\n";

    for (const Config& cf : configs) {
        CubesDesc d;
        d.count = cf.count;
        d.size = o.cube_size;
        d.gap = cf.gap;
        CubesScene cs = make_cubes(d);
        CameraDesc cd;
        cd.view = "anterior";
        // The camera of every benchmark figure so far: azimuth and elevation had the opposite
        // signs of VTK's until issue 23, which flipped them.
        cd.azimuth = -30;
        cd.elevation = -20;
        Camera base = scene_camera(cd, cs.volumes, static_cast<double>(o.width) / o.height);
        RenderSettings st;
        st.width = o.width;
        st.height = o.height;
        st.sample_distance = 1.0;
        st.subspace_length = cf.k;
        // K exists only with the sample array: the K sweep is the paper's method.
        st.sample_array = o.sample_array || cf.experiment == "k-sweep";
        bool overlapping = false;
        for (size_t a = 0; a < cs.volumes.size(); ++a)
            for (size_t b = a + 1; b < cs.volumes.size(); ++b)
                overlapping |= volumes_overlap(cs.volumes[a], cs.volumes[b]);
        ReferenceSettings rs;
        rs.refine = o.reference_refine;
        Image ref = opaque(render_reference(cs.volumes, base, st, rs));
        auto row = [&](const std::string& backend) {
            BenchRow r;
            r.experiment = cf.experiment;
            r.count = cf.count;
            r.gap = cf.gap;
            r.backend = backend;
            r.k = cf.k;
            r.width = o.width;
            r.height = o.height;
            r.frames = o.frames;
            return r;
        };

        const size_t first_row = rep.rows.size();
        // mvr's CPU backend. Its frames take milliseconds and VTK's up to seconds, and this
        // machine's speed drifts over minutes: the CPU frames are timed in three rounds, before
        // the GL backend, between it and VTK, and after VTK, so that their median spans the
        // time the other backends were measured in.
        // Each round starts with a measurement of the long-ray throughput, so that a frame and
        // its floor come from the same minutes, and untimed frames (kWarmMs, kWarmFrames) of
        // the camera turning towards the first timed one: after the other backends' work, the
        // throughput measurement or an idle moment the first frames here run up to 2.5 times as
        // long as the steady ones that an interactive rotation sees.
        // The frames go to one image kept between them, as in a viewer (FrameBuffer).
        size_t cpu_row = 0;
        FrameBuffer fb;
        std::vector<double> cpu_ms, rates;
        double samples = 0, needed = 0;
        int cpu_done = 0;
        auto cpu_frames = [&](int until) {
            if (!o.runs("mvr-cpu")) return;
            if (cpu_done < until) {
                rates.push_back(throughput.measure(1));
                const auto w0 = Clock::now();
                do
                    render_cpu(fb, cs.volumes, frame_camera(base, cpu_done - kWarmFrames), st);
                while (std::chrono::duration<double, std::milli>(Clock::now() - w0).count() < kWarmMs);
                for (int w = kWarmFrames; w > 0; --w) render_cpu(fb, cs.volumes, frame_camera(base, cpu_done - w), st);
            }
            for (; cpu_done < until; ++cpu_done) {
                RenderStats s;
                render_cpu(fb, cs.volumes, frame_camera(base, cpu_done), st, &s);
                cpu_ms.push_back(s.seconds * 1e3);
                samples += s.samples;
                needed += s.samples_needed;
            }
            if (cpu_done < o.frames) return;
            BenchRow& r = rep.rows[cpu_row];
            r.overshoot = needed > 0 ? samples / needed : 1.0;
            r.median_ms = median(cpu_ms);
            r.fps = 1e3 / r.median_ms;
            r.samples_per_pixel = samples / o.frames / (double(o.width) * o.height);
            r.floor_ms = samples / o.frames / median(rates) * 1e3;
        };
        if (o.runs("mvr-cpu")) {
            BenchRow r = row("mvr-cpu");
            RenderStats ps;
            r.error = image_error(opaque(render_cpu(cs.volumes, base, st, &ps)), ref);
            r.rays = static_cast<long long>(ps.rays);
            r.packet_rays = static_cast<long long>(ps.packet_rays);
            r.queue_rays = static_cast<long long>(ps.queue_rays);
            r.overlap_steps = static_cast<long long>(ps.packet_overlap_steps);
            r.direct_subspaces = static_cast<long long>(ps.single_volume_subspaces);
            r.array_subspaces = static_cast<long long>(ps.subspaces - ps.single_volume_subspaces);
            r.paths = ps.paths();
            cpu_row = rep.rows.size();
            rep.rows.push_back(r);
            cpu_frames((o.frames + 2) / 3);
        }
        if (o.runs("mvr-gl")) {  // mvr's GL backend: the mapper in a VTK window, timed like VTK's own
            BenchRow r = row("mvr-gl");
            VtkRig rig(o.width, o.height);
            auto m = vtkSmartPointer<vtkMvrSubspaceMapper>::New();
            m->SetBackendToGL();
            m->SetRenderSettings(st);  // every setting of the CPU row
            m->SetVolumes(cs.volumes);  // mvr's own volumes, not converted to VTK and back
            vtkNew<vtkVolume> holder;
            holder->SetMapper(m);
            rig.ren->AddVolume(holder);
            rig.frame(base);  // warm-up: program build, uploads
            r.error = image_error(rig.grab(), ref);
            r.gl_subset_fraction = m->GetLastSubsetFraction();
            time_frames(rig, base, o.frames, r);
            rep.rows.push_back(r);
        }
        cpu_frames((2 * o.frames + 2) / 3);
        if (o.vtk && cf.experiment == "distance") {
            for (int separate = 0; separate < 2; ++separate) {
                if (!o.runs(separate ? "vtk-separate" : "vtk-multivolume")) continue;
                BenchRow r = row(separate ? "vtk-separate" : "vtk-multivolume");
                r.correct = !(separate && overlapping);
                VtkRig rig(o.width, o.height);
                std::vector<vtkSmartPointer<vtkGPUVolumeRayCastMapper>> mappers;
                vtkconv::VtkVolumes parts;
                std::vector<vtkSmartPointer<vtkVolume>> vols;
                if (!separate) {
                    auto m = vtkSmartPointer<vtkGPUVolumeRayCastMapper>::New();
                    m->SetSampleDistance(static_cast<float>(st.sample_distance));
                    m->AutoAdjustSampleDistancesOff();
                    parts = vtkconv::make_vtk_volumes(cs.volumes, m);
                    rig.ren->AddVolume(parts.multi);
                    mappers.push_back(m);
                } else {
                    for (const auto& v : cs.volumes) {
                        auto m = vtkSmartPointer<vtkGPUVolumeRayCastMapper>::New();
                        m->SetSampleDistance(static_cast<float>(st.sample_distance));
                        m->AutoAdjustSampleDistancesOff();
                        auto p = vtkconv::make_vtk_volumes({v}, m);  // one port
                        auto vol = vtkSmartPointer<vtkVolume>::New();
                        vol->SetMapper(m);
                        vol->SetProperty(p.volumes[0]->GetProperty());
                        vol->SetUserMatrix(p.volumes[0]->GetUserMatrix());
                        rig.ren->AddVolume(vol);
                        mappers.push_back(m);
                        vols.push_back(vol);
                        parts.images.push_back(p.images[0]);
                    }
                }
                rig.frame(base);  // warm-up: shader compilation, texture upload
                r.error = image_error(rig.grab(), ref);
                time_frames(rig, base, o.frames, r);
                rep.rows.push_back(r);
            }
        }
        cpu_frames(o.frames);
        for (auto it = rep.rows.begin() + first_row; it != rep.rows.end(); ++it) {
            std::snprintf(buf, sizeof buf,
                          "%-9s %d cubes gap %5.2f K %3d  %-16s %9.2f ms %8.2f fps  spp %7.2f  rmse %.4f max %.3f%s\n",
                          it->experiment.c_str(), it->count, it->gap, it->k, it->backend.c_str(), it->median_ms,
                          it->fps, it->samples_per_pixel, it->error.rmse, it->error.max_abs,
                          it->correct ? "" : "  (wrong where volumes overlap)");
            log << buf << std::flush;
        }
    }
    rep.kernel_throughput = median(throughput.all);
    rep.throughput_lo = *std::min_element(throughput.all.begin(), throughput.all.end());
    rep.throughput_hi = *std::max_element(throughput.all.begin(), throughput.all.end());
    return rep;
}

std::string BenchReport::table() const {
    std::ostringstream out;
    char buf[512];
    out << "machine: " << machine << "\n";
    std::snprintf(buf, sizeof buf,
                  "mvr-cpu kernel throughput (long rays): %.1f M samples/s (median; %.1f-%.1f over the run, "
                  "measured next to each placement's CPU frames, whose floor uses its own)\n\n",
                  kernel_throughput / 1e6, throughput_lo / 1e6, throughput_hi / 1e6);
    out << buf;
    out << "cubes gap  | mvr-cpu fps  rmse   | mvr-gl fps  rmse   | vtk-multi fps rmse  | vtk-sep fps rmse      | cpu/multi  cpu/sep  gl/multi  gl/sep  cpu frame/floor  taken/needed\n";
    std::map<std::pair<int, double>, std::map<std::string, const BenchRow*>> by;
    for (const auto& r : rows)
        if (r.experiment == "distance") by[{r.count, r.gap}][r.backend] = &r;
    int misses = 0;
    std::string missed;
    for (const auto& [key, m] : by) {
        auto get = [&](const char* b) -> const BenchRow* {
            auto it = m.find(b);
            return it == m.end() ? nullptr : it->second;
        };
        const BenchRow *c = get("mvr-cpu"), *vm = get("vtk-multivolume"), *vs = get("vtk-separate"),
                       *gl = get("mvr-gl");
        if (!c) continue;
        double rm = vm ? c->fps / vm->fps : NAN, rs = vs ? c->fps / vs->fps : NAN;
        double gm = gl && vm ? gl->fps / vm->fps : NAN, gs = gl && vs ? gl->fps / vs->fps : NAN;
        double fl = c->floor_ms > 0 ? c->median_ms / c->floor_ms : NAN;
        std::snprintf(buf, sizeof buf,
                      "%d   %5.2f  | %9.1f  %.4f  | %8.1f  %.4f  | %9.2f  %.4f  | %9.1f  %.4f%s | %8.1fx %7.2fx %7.1fx %6.2fx %11.2fx %10.2fx\n",
                      key.first, key.second, c->fps, c->error.rmse, gl ? gl->fps : NAN,
                      gl ? gl->error.rmse : NAN, vm ? vm->fps : NAN,
                      vm ? vm->error.rmse : NAN, vs ? vs->fps : NAN, vs ? vs->error.rmse : NAN,
                      vs && !vs->correct ? "*" : " ", rm, rs, gm, gs, fl, c->overshoot);
        out << buf;
        // Targets (issue 5): 50x multi at 50% overlap, 100x touching and at every gap;
        // 2x separate volumes where they are correct; within 3x of the floor.
        double need = key.second < 0 ? 50 : 100;
        auto miss = [&](const std::string& what) {
            ++misses;
            missed += "  " + what + "\n";
        };
        char w[200];
        if (vm && rm < need) {
            std::snprintf(w, sizeof w, "%d cubes gap %.2f: cpu/vtk-multi %.1fx < %.0fx (%.0f%% short)", key.first, key.second, rm, need, 100 * (1 - rm / need));
            miss(w);
        }
        if (vs && vs->correct && rs < 2) {
            std::snprintf(w, sizeof w, "%d cubes gap %.2f: cpu/vtk-separate %.2fx < 2x (%.0f%% short)", key.first, key.second, rs,
                          100 * (1 - rs / 2));
            miss(w);
        }
        if (fl > 3) {
            std::snprintf(w, sizeof w, "%d cubes gap %.2f: frame %.2fx the floor > 3x (%.0f%% over)", key.first, key.second, fl,
                          100 * (fl / 3 - 1));
            miss(w);
        }
        // GL (issue 5): 10x multi at 50% overlap, 20x touching, 50x at gaps >= 2; 0.8x separate.
        if (gl && vm) {
            double gneed = key.second < 0 ? 10 : key.second < 2 ? 20 : 50;
            if (gm < gneed) {
                std::snprintf(w, sizeof w, "%d cubes gap %.2f: gl/vtk-multi %.1fx < %.0fx (%.0f%% short)", key.first, key.second, gm, gneed, 100 * (1 - gm / gneed));
                miss(w);
            }
        }
        if (gl && vs && vs->correct && gs < 0.8) {
            std::snprintf(w, sizeof w, "%d cubes gap %.2f: gl/vtk-separate %.2fx < 0.8x (%.0f%% short)", key.first, key.second, gs,
                          100 * (1 - gs / 0.8));
            miss(w);
        }
        if (c->overshoot > 1.1) {
            std::snprintf(w, sizeof w, "%d cubes gap %.2f: %.2fx the samples needed > 1.1x (%.0f%% over)", key.first, key.second,
                          c->overshoot, 100 * (c->overshoot / 1.1 - 1));
            miss(w);
        }
    }
    out << "(* vtk-separate is wrong where volumes overlap: it composites whole volumes in depth order)\n";
    out << "\nK sweep (2 cubes, touching):\n";
    for (const auto& r : rows)
        if (r.experiment == "k-sweep") {
            std::snprintf(buf, sizeof buf, "  K %3d  %-8s %8.1f fps, %.2f samples/pixel, rmse %.4f\n", r.k,
                          r.backend.c_str(), r.fps, r.samples_per_pixel, r.error.rmse);
            out << buf;
        }
    // Which path ran how often, frame 0 of each configuration.
    out << "\npaths (frame 0):\n";
    for (const auto& [key, m] : by) {
        auto c = m.find("mvr-cpu"), g = m.find("mvr-gl");
        if (c != m.end() && !c->second->paths.empty()) {
            std::snprintf(buf, sizeof buf, "  %d cubes gap %5.2f  mvr-cpu: ", key.first, key.second);
            out << buf << c->second->paths << "\n";
        }
        if (g != m.end() && g->second->gl_subset_fraction >= 0) {
            std::snprintf(buf, sizeof buf,
                          "  %d cubes gap %5.2f  mvr-gl: %.0f%% of the drawn pixels ran a program of fewer volumes than the scene's\n",
                          key.first, key.second, 100 * g->second->gl_subset_fraction);
            out << buf;
        }
    }
    for (const auto& r : rows)
        if (r.experiment == "k-sweep" && r.backend == "mvr-cpu" && !r.paths.empty()) {
            std::snprintf(buf, sizeof buf, "  K sweep K %3d       mvr-cpu: ", r.k);
            out << buf << r.paths << "\n";
        }
    std::set<std::string> ran;
    for (const auto& r : rows) ran.insert(r.backend);
    std::string left_out;
    for (const char* b : {"mvr-cpu", "mvr-gl", "vtk-multivolume", "vtk-separate"})
        if (!ran.count(b)) left_out += std::string(left_out.empty() ? "" : ", ") + b;
    out << "\n";
    if (!left_out.empty()) out << "a partial run (left out: " << left_out << "): only the targets of what ran were checked\n";
    out << (misses ? "targets NOT met (" + std::to_string(misses) + "):\n" + missed
                   : std::string(left_out.empty() ? "all targets met\n" : "no target that was checked was missed\n"));
    return out.str();
}

void write_bench_csv(const BenchReport& r, const std::string& path) {
    std::ofstream out(path);
    if (!out) fail(path + ": cannot write");
    out << "experiment,count,gap,backend,k,width,height,frames,median_ms,fps,samples_per_pixel,floor_ms,overshoot,rmse,max_abs,psnr,correct,"
           "rays,packet_rays,queue_rays,overlap_steps,direct_subspaces,array_subspaces,gl_subset_fraction\n";
    for (const auto& x : r.rows) {
        char buf[768];
        std::snprintf(buf, sizeof buf, "%s,%d,%g,%s,%d,%d,%d,%d,%.4f,%.4f,%.4f,%.4f,%.4f,%.6g,%.6g,%.3f,%d,%lld,%lld,%lld,%lld,%lld,%lld,%.4f\n",
                      x.experiment.c_str(), x.count, x.gap, x.backend.c_str(), x.k, x.width, x.height,
                      x.frames, x.median_ms, x.fps, x.samples_per_pixel, x.floor_ms, x.overshoot, x.error.rmse,
                      x.error.max_abs, x.error.psnr, x.correct ? 1 : 0, x.rays, x.packet_rays, x.queue_rays,
                      x.overlap_steps, x.direct_subspaces, x.array_subspaces, x.gl_subset_fraction);
        out << buf;
    }
}

void plot_bench(const BenchReport& r, const std::string& dir) {
    const std::map<std::string, std::array<int, 3>> colours = {
        {"mvr-cpu", {200, 40, 40}}, {"mvr-gl", {230, 140, 20}}, {"vtk-multivolume", {40, 80, 200}},
        {"vtk-separate", {120, 120, 120}}};
    std::set<int> counts;
    for (const auto& x : r.rows) counts.insert(x.count);
    for (int n : counts) {
        Plot p;
        p.title = "fps against distance, " + std::to_string(n) + " cubes (gap in cube sizes; -0.5 = 50% overlap)";
        p.xlabel = "gap between cubes (cube sizes)";
        p.ylabel = "frames per second (log)";
        p.log_y = true;
        std::map<std::string, PlotSeries> s;
        for (const auto& x : r.rows) {
            if (x.experiment != "distance" || x.count != n) continue;
            auto& ser = s[x.backend];
            ser.name = x.backend;
            auto it = colours.find(x.backend);
            if (it != colours.end()) ser.rgb = it->second;
            ser.dashed = x.backend == "vtk-separate";
            ser.points.emplace_back(x.gap, x.fps);
        }
        for (auto& kv : s) p.series.push_back(kv.second);
        write_plot(p, dir + "/fps_vs_distance_" + std::to_string(n) + "_cubes.png");
    }
    Plot k;
    k.title = "fps against the sample array length K (2 cubes, touching)";
    k.xlabel = "K (samples per subspace)";
    k.ylabel = "frames per second";
    std::map<std::string, PlotSeries> s;
    for (const auto& x : r.rows) {
        if (x.experiment != "k-sweep") continue;
        auto& ser = s[x.backend];
        // The K sweep runs the paper's method: the CPU backend with its sample array.
        ser.name = x.backend == "mvr-cpu" ? "mvr-cpu (sample array)" : x.backend;
        auto it = colours.find(x.backend);
        if (it != colours.end()) ser.rgb = it->second;
        ser.points.emplace_back(x.k, x.fps);
    }
    for (auto& kv : s) k.series.push_back(kv.second);
    write_plot(k, dir + "/fps_vs_k.png");
}

}  // namespace mvr
