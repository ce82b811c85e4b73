#include "ui/bench/scene_bench.h"

#include <vtkColorTransferFunction.h>
#include <vtkDataArray.h>
#include <vtkPointData.h>
#include <vtkGPUVolumeRayCastMapper.h>
#include <vtkImageData.h>
#include <vtkMultiVolume.h>
#include <vtkPiecewiseFunction.h>
#include <vtkVolume.h>
#include <vtkVolumeProperty.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <ostream>
#include <sstream>
#include <thread>

#include "plugin/base/error.h"
#include "plugin/core/raycaster.h"
#include "plugin/vtk/gl/gl_renderer.h"
#include "plugin/vtk/vtkMvrSubspaceMapper.h"
#include "plugin/vtk/vtk_convert.h"
#include "plugin/vtk/vtk_scene.h"
#include "ui/bench/measure.h"
#include "ui/bench/vtk_rig.h"
#include "ui/scene/png.h"
#include "ui/scene/scene.h"

namespace mvr {

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// One backend of the bench: renders frame f of the turning camera; grab() reads frame 0 back.
struct Backend {
    std::string name;
    std::string note;
    virtual ~Backend() = default;
    virtual void frame(const Camera& c) = 0;
    virtual Image picture() = 0;  // opaque over black, of the last frame
};

struct CpuBackend : Backend {
    const Scene& s;
    FrameBuffer fb;
    Image last;
    explicit CpuBackend(const Scene& sc) : s(sc) { name = "mvr-cpu"; }
    void frame(const Camera& c) override { render_cpu(fb, s.plan.volumes, c, s.plan.settings); }
    Image picture() override { return opaque(fb.image()); }
};

struct RigBackend : Backend {
    VtkRig rig;
    RigBackend(int w, int h) : rig(w, h) {}
    void frame(const Camera& c) override { rig.frame(c); }
    Image picture() override { return rig.grab(); }
};

// mvr's mapper handed the scene's own volumes (what `mvr render --backend gl` does).
struct GlBackend : RigBackend {
    vtkSmartPointer<vtkMvrSubspaceMapper> mapper = vtkSmartPointer<vtkMvrSubspaceMapper>::New();
    vtkNew<vtkVolume> holder;
    GlBackend(const Scene& s, int w, int h) : RigBackend(w, h) {
        name = "mvr-gl";
        mapper->SetBackendToGL();
        mapper->SetRenderSettings(s.plan.settings);
        mapper->SetVolumes(s.plan.volumes);
        holder->SetMapper(mapper);
        rig.ren->AddVolume(holder);
    }
};

// The lowest value the voxel type holds: where the cut inputs put the voxels outside a tissue.
double lowest_stored(ScalarType t) {
    switch (t) {
        case ScalarType::UInt8: return 0;
        case ScalarType::Int8: return -128;
        case ScalarType::UInt16: return 0;
        case ScalarType::Int16: return -32768;
        case ScalarType::UInt32: return 0;
        case ScalarType::Int32: return -2147483648.0;
        default: return -1e30;
    }
}

// VTK's multi-volume with one input per tissue: its crop box with the voxels outside the mask
// set to the type's lowest value, and the tissue's transfer function given opacity 0 there.
struct VtkMultiBackend : RigBackend {
    vtkSmartPointer<vtkGPUVolumeRayCastMapper> mapper = vtkSmartPointer<vtkGPUVolumeRayCastMapper>::New();
    vtkconv::VtkVolumes parts;
    std::vector<vtkSmartPointer<vtkImageData>> cut;
    VtkMultiBackend(const Scene& s, int w, int h) : RigBackend(w, h) {
        name = "vtk-multivolume";
        mapper->SetSampleDistance(static_cast<float>(s.plan.settings.sample_distance));
        mapper->AutoAdjustSampleDistancesOff();
        parts = vtkconv::make_vtk_volumes(s.plan.volumes, mapper);
        int cut_count = 0;
        for (size_t i = 0; i < s.plan.volumes.size(); ++i) {
            const RenderVolume& v = s.plan.volumes[i];
            if (!v.mask) continue;
            auto img = vtkconv::grid_to_vtk(*v.grid, v.crop);  // a copy of the crop box
            // Just below the data and the TF (in value units: grid_to_vtk applies a non-trivial
            // rescale into float), not at the type's lowest value: VTK sizes its opacity
            // table by the scalar range and samples a range of 2^16 too coarsely.
            vtkDataArray* a = img->GetPointData()->GetScalars();
            double range[2];
            a->GetRange(range);
            double tlo = 0, thi = 0;
            v.tf.range(&tlo, &thi);
            const double span = std::max(range[1], thi) - std::min(range[0], tlo);
            const double type_low = lowest_stored(v.grid->type) * v.grid->rescale_slope + v.grid->rescale_intercept;
            const double low = std::max(type_low, std::min(range[0], tlo) - std::max(1.0, 0.01 * span));
            for (vtkIdType q = 0; q < a->GetNumberOfTuples(); ++q)
                if ((*v.mask)[static_cast<size_t>(q)] < 128) a->SetTuple1(q, low);
            mapper->SetInputDataObject(static_cast<int>(i), img);
            cut.push_back(img);
            vtkVolumeProperty* p = parts.volumes[i]->GetProperty();
            double lo = 0, hi = 0;
            v.tf.range(&lo, &hi);
            if (low < lo) {
                p->GetScalarOpacity()->AddPoint(low, 0.0);
                p->GetScalarOpacity()->AddPoint(std::min(lo, low + std::max(1e-6, (hi - lo) * 1e-6)), 0.0);
            }
            ++cut_count;
        }
        note = std::to_string(cut_count) + " of " + std::to_string(s.plan.volumes.size()) +
               " inputs cut to their masks (a fringe where VTK interpolates across the cut)";
        rig.ren->AddVolume(parts.multi);
    }
};

// One VTK volume of the CT with the label map as a label-map mask: one transfer function per
// label, the way a VTK application renders a segmentation without mvr.
struct VtkLabelMapBackend : RigBackend {
    vtkSmartPointer<vtkGPUVolumeRayCastMapper> mapper = vtkSmartPointer<vtkGPUVolumeRayCastMapper>::New();
    vtkSmartPointer<vtkImageData> ct, labels;
    vtkNew<vtkVolume> volume;
    vtkNew<vtkVolumeProperty> prop;
    std::vector<vtkSmartPointer<vtkVolumeProperty>> tfs;
    VtkLabelMapBackend(const Scene& s, int w, int h) : RigBackend(w, h) {
        name = "vtk-labelmap";
        const auto& vols = s.plan.volumes;
        IndexBox box = vols.front().crop;
        for (const auto& v : vols) {
            if (v.grid != vols.front().grid || max_abs_diff(v.transform, Mat4::identity()) != 0 || !v.mask)
                fail("tissues moved, on other grids or without masks: one label map cannot hold them");
            for (int a = 0; a < 3; ++a) {
                box.lo[a] = std::min(box.lo[a], v.crop.lo[a]);
                box.hi[a] = std::max(box.hi[a], v.crop.hi[a]);
            }
        }
        if (vols.size() > 255) fail("more than 255 tissues");
        ct = vtkconv::grid_to_vtk(*vols.front().grid, box);
        const auto bs = box.size();
        std::vector<uint8_t> lab(static_cast<size_t>(bs[0]) * bs[1] * bs[2], 0);
        for (size_t i = 0; i < vols.size(); ++i) {
            const auto& v = vols[i];
            const auto cs = v.crop.size();
            size_t q = 0;
            for (int k = 0; k < cs[2]; ++k)
                for (int j = 0; j < cs[1]; ++j)
                    for (int x = 0; x < cs[0]; ++x, ++q) {
                        if ((*v.mask)[q] < 128) continue;
                        const size_t o = (static_cast<size_t>(k + v.crop.lo[2] - box.lo[2]) * bs[1] +
                                          (j + v.crop.lo[1] - box.lo[1])) * bs[0] + (x + v.crop.lo[0] - box.lo[0]);
                        lab[o] = static_cast<uint8_t>(i + 1);
                    }
        }
        labels = vtkconv::mask_to_vtk(*vols.front().grid, box, lab);
        mapper->SetInputData(ct);
        mapper->SetMaskInput(labels);
        mapper->SetMaskTypeToLabelMap();
        mapper->SetSampleDistance(static_cast<float>(s.plan.settings.sample_distance));
        mapper->AutoAdjustSampleDistancesOff();
        // Label 0 (no tissue) draws nothing; label i + 1 has tissue i's functions.
        vtkNew<vtkPiecewiseFunction> none;
        none->AddPoint(-1e30, 0.0);
        none->AddPoint(1e30, 0.0);
        prop->SetScalarOpacity(none);
        for (size_t i = 0; i < vols.size(); ++i) {
            auto p = vtkSmartPointer<vtkVolumeProperty>::New();
            vtkconv::tf_to_vtk(vols[i].tf, p);
            tfs.push_back(p);
            prop->SetLabelColor(static_cast<int>(i + 1), p->GetRGBTransferFunction());
            prop->SetLabelScalarOpacity(static_cast<int>(i + 1), p->GetScalarOpacity());
        }
        prop->SetScalarOpacityUnitDistance(vols.front().tf.unit_distance);
        prop->SetInterpolationTypeToLinear();
        prop->ShadeOff();
        volume->SetMapper(mapper);
        volume->SetProperty(prop);
        rig.ren->AddVolume(volume);
        note = "labels of " + std::to_string(vols.size()) + " tissues, nearest-neighbour label lookup";
    }
};

bool wanted(const SceneBenchOptions& o, const std::string& b) {
    return o.backends.empty() || std::find(o.backends.begin(), o.backends.end(), b) != o.backends.end();
}

}  // namespace

SceneBenchReport run_scene_bench(const SceneBenchOptions& o, std::ostream& log) {
    SceneDesc d = load_scene_desc(o.scene);
    if (o.width > 0) d.render.width = o.width;
    if (o.height > 0) d.render.height = o.height;
    const Scene s = build_scene(d);
    if (s.plan.volumes.empty()) fail(o.scene + ": nothing to render (see `mvr plan`)");
    const RenderSettings& st = s.plan.settings;
    SceneBenchReport rep;
    rep.scene = o.scene;
    rep.width = st.width;
    rep.height = st.height;
    rep.frames = o.frames;
    rep.rounds = o.rounds;
    rep.volumes = s.plan.volumes.size();

    std::string why;
    const bool have_gl = gl::gl_context_available(&why);
    std::vector<std::unique_ptr<Backend>> backends;
    std::vector<SceneBenchRow> rows;
    auto add = [&](const std::string& name, auto make) {
        if (!wanted(o, name)) return;
        SceneBenchRow r;
        r.backend = name;
        try {
            if (name != "mvr-cpu" && !have_gl) fail("no OpenGL: " + why);
            backends.push_back(make());
            r.note = backends.back()->note;
            r.ran = true;
        } catch (const std::exception& e) {
            r.note = e.what();
            backends.push_back(nullptr);
        }
        rows.push_back(r);
    };
    add("mvr-cpu", [&] { return std::make_unique<CpuBackend>(s); });
    add("mvr-gl", [&] { return std::make_unique<GlBackend>(s, st.width, st.height); });
    add("vtk-multivolume", [&]() -> std::unique_ptr<Backend> {
        if (s.plan.volumes.size() > 10)
            fail(std::to_string(s.plan.volumes.size()) + " volumes: VTK's vtkMultiVolume takes at most 10 inputs");
        return std::make_unique<VtkMultiBackend>(s, st.width, st.height);
    });
    add("vtk-labelmap", [&] { return std::make_unique<VtkLabelMapBackend>(s, st.width, st.height); });
    log << o.scene << ": " << rep.volumes << " volumes, "
        << st.width << "x" << st.height << ", step " << st.sample_distance << " mm\n";

    auto t0 = Clock::now();
    ReferenceSettings rs;
    rs.refine = o.reference_refine;
    const Image ref = opaque(render_reference(s.plan.volumes, s.camera, st, rs));
    rep.reference_seconds = ms_since(t0) / 1e3;
    log << "reference (double precision, step / " << rs.refine << "): " << rep.reference_seconds << " s\n";

    // Frame 0 of each backend: the set-up time and the picture.
    std::vector<std::pair<std::string, Image>> pictures = {{"reference", ref}};
    for (size_t i = 0; i < backends.size(); ++i) {
        if (!backends[i]) continue;
        try {
            t0 = Clock::now();
            backends[i]->frame(s.camera);
            rows[i].first_ms = ms_since(t0);
            const Image pic = backends[i]->picture();
            rows[i].error = image_error(pic, ref);
            pictures.emplace_back(rows[i].backend, pic);
        } catch (const std::exception& e) {
            rows[i].note = e.what();
            rows[i].ran = false;
            backends[i].reset();
        }
    }
    std::vector<std::vector<double>> all(backends.size()), medians(backends.size());
    for (int round = 0; round < o.rounds; ++round)
        for (size_t i = 0; i < backends.size(); ++i) {
            if (!backends[i]) continue;
            std::vector<double> ms;
            for (int f = 1; f <= o.frames; ++f) {
                t0 = Clock::now();
                backends[i]->frame(frame_camera(s.camera, f));
                ms.push_back(ms_since(t0));
            }
            medians[i].push_back(median(ms));
            all[i].insert(all[i].end(), ms.begin(), ms.end());
        }
    for (size_t i = 0; i < backends.size(); ++i) {
        SceneBenchRow& r = rows[i];
        if (!backends[i]) continue;
        r.median_ms = median(all[i]);
        r.fps = 1e3 / r.median_ms;
        r.lo_ms = *std::min_element(medians[i].begin(), medians[i].end());
        r.hi_ms = *std::max_element(medians[i].begin(), medians[i].end());
    }
    rep.rows = rows;
    std::string gl_name = "none";
    for (auto& b : backends)  // (after a frame: the window has its context)
        if (auto* rb = dynamic_cast<RigBackend*>(b.get())) {
            gl_name = rb->rig.renderer();
            break;
        }
    char buf[512];
    std::snprintf(buf, sizeof buf, "%s, %u hardware threads; GL: %s", cpu_name().c_str(),
                  std::thread::hardware_concurrency(), gl_name.c_str());
    rep.machine = buf;
    rep.pictures = std::move(pictures);
    return rep;
}

std::string SceneBenchReport::table() const {
    std::ostringstream out;
    char buf[512];
    out << "scene " << scene << ": " << volumes << " volumes, " << width << "x" << height << ", "
        << frames << " frames x " << rounds << " rounds per backend; machine: " << machine << "\n";
    std::snprintf(buf, sizeof buf, "%-16s %10s %9s %17s %11s %9s %8s\n", "backend", "median ms", "fps",
                  "rounds ms", "first ms", "rmse", "max");
    out << buf;
    for (const auto& r : rows) {
        if (!r.ran) {
            std::snprintf(buf, sizeof buf, "%-16s not run: %s\n", r.backend.c_str(), r.note.c_str());
            out << buf;
            continue;
        }
        std::snprintf(buf, sizeof buf, "%-16s %10.2f %9.2f %8.2f-%-8.2f %11.1f %9.4f %8.3f%s%s\n",
                      r.backend.c_str(), r.median_ms, r.fps, r.lo_ms, r.hi_ms, r.first_ms, r.error.rmse,
                      r.error.max_abs, r.note.empty() ? "" : "  ", r.note.c_str());
        out << buf;
    }
    // Speed-ups of mvr's rows over VTK's, with the spread of the rounds (worst and best pair).
    for (const auto& m : rows) {
        if (!m.ran || m.backend.rfind("mvr-", 0) != 0) continue;
        for (const auto& v : rows) {
            if (!v.ran || v.backend.rfind("vtk-", 0) != 0) continue;
            std::snprintf(buf, sizeof buf, "%s / %s: %.2fx (rounds %.2f-%.2fx)\n", m.backend.c_str(),
                          v.backend.c_str(), v.median_ms / m.median_ms, v.lo_ms / m.hi_ms, v.hi_ms / m.lo_ms);
            out << buf;
        }
    }
    return out.str();
}

void write_scene_bench(const SceneBenchReport& r, const SceneBenchOptions& o) {
    std::filesystem::create_directories(o.out_dir);
    std::string stem = o.scene == "default" ? "default" : std::filesystem::path(o.scene).stem().string();
    std::ofstream csv(o.out_dir + "/bench_scene_" + stem + ".csv");
    csv << "backend,width,height,volumes,frames,rounds,median_ms,fps,round_lo_ms,round_hi_ms,first_ms,rmse,max_abs,note\n";
    for (const auto& row : r.rows) {
        csv << row.backend << "," << r.width << "," << r.height << "," << r.volumes << "," << r.frames << ","
            << r.rounds << "," << row.median_ms << "," << row.fps << "," << row.lo_ms << "," << row.hi_ms << ","
            << row.first_ms << "," << row.error.rmse << "," << row.error.max_abs << ",\"" << row.note << "\"\n";
    }
    std::ofstream(o.out_dir + "/bench_scene_" + stem + ".txt") << r.table();
    const float black[3] = {0, 0, 0};
    for (const auto& [name, pic] : r.pictures)
        write_png(pic, black, o.out_dir + "/bench_scene_" + stem + "_" + name + ".png");
    if (!csv) fail(o.out_dir + "/bench_scene_" + stem + ".csv: could not write");
}

}  // namespace mvr
