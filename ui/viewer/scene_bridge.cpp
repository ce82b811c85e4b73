#include "ui/viewer/scene_bridge.h"

#include <vtkMatrix4x4.h>
#include <vtkMultiVolume.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkVolume.h>
#include <vtkVolumeProperty.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "plugin/base/error.h"
#include "plugin/base/json.h"
#include "plugin/vtk/vtkMvrSubspaceMapper.h"
#include "plugin/vtk/vtk_convert.h"
#include "transfer_functions/tf_io.h"
#include "ui/scene/embedded.h"

namespace mvr::viewer {

Scene load_viewer_scene(const std::string& path) {
    return build_scene(load_scene_desc(path.empty() ? "default" : path));
}

RenderSettings scene_settings(const Scene& s) { return s.plan.settings; }
std::string scene_backend(const Scene& s) { return s.desc.backend; }

namespace {

json::Value numbers(std::initializer_list<double> v) {
    json::Value a = json::Value::make_array();
    for (double x : v) a.push(json::Value::make_number(x));
    return a;
}

}  // namespace

std::string scene_config_json(const Scene& s, const ViewModel& m, const Camera& cam, int width,
                              int height) {
    namespace fs = std::filesystem;
    const SceneDesc& d = s.desc;
    if (d.data.kind == DataDesc::Kind::Cubes)
        fail(d.file +
             ": a \"cubes\" scene cannot be saved with its edits (its volumes are no tissues)");
    if (d.data.atlas_parcels > 0)
        fail(d.file +
             ": an \"atlas\" scene cannot be saved with its edits (give its tissues instead)");
    const bool builtin = d.file == "<default>";
    json::Value src =
        builtin ? json::parse(kDefaultSceneJson, "<default>") : json::parse_file(d.file);
    const json::Value* data = src.find("data");
    if (!data) fail(d.file + ": no \"data\"");
    json::Value out_data = *data;
    // Paths become absolute (they were relative to the config's folder).
    for (const char* k : {"ct", "labels", "label_names"}) {
        const json::Value* v = data->find(k);
        if (!v || !v->is_string() || v->string == "phantom") continue;
        std::string p = v->string;
        if (!builtin && !fs::path(p).is_absolute())
            p = (fs::path(d.file).parent_path() / p).lexically_normal().string();
        out_data.set(k, json::Value::make_string(fs::absolute(p).lexically_normal().string()));
    }
    json::Value root = json::Value::make_object();
    root.set("description", json::Value::make_string("saved by mvr view from " + d.file));
    root.set("data", out_data);
    json::Value tissues = json::Value::make_array();
    for (size_t i = 0; i < m.size(); ++i) {
        const TissueEdit& t = m.tissues[i];
        json::Value o = json::Value::make_object();
        o.set("name", json::Value::make_string(t.name));
        for (const auto& td : d.tissues) {
            if (td.name != t.name) continue;
            json::Value labels = json::Value::make_array();
            for (int l : td.labels) labels.push(json::Value::make_number(l));
            for (const auto& n : td.label_names) labels.push(json::Value::make_string(n));
            if (!labels.array.empty()) o.set("labels", labels);
            if (td.preintegrated) o.set("preintegrated", json::Value::make_bool(true));
        }
        o.set("transfer_function", transfer_function_to_json(m.tf(i)));
        const Mat4 mt = m.transform(i);
        json::Value mat = json::Value::make_array();
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) mat.push(json::Value::make_number(mt(r, c)));
        json::Value tr = json::Value::make_object();
        tr.set("matrix", mat);
        o.set("transform", tr);
        o.set("visible", json::Value::make_bool(t.visible));
        if (m.base(i).interpolation == Interpolation::Nearest)
            o.set("interpolation", json::Value::make_string("nearest"));
        tissues.push(o);
    }
    root.set("tissues", tissues);
    json::Value c = json::Value::make_object();
    c.set("position", numbers({cam.position.x, cam.position.y, cam.position.z}));
    c.set("focal_point", numbers({cam.focal_point.x, cam.focal_point.y, cam.focal_point.z}));
    c.set("view_up", numbers({cam.view_up.x, cam.view_up.y, cam.view_up.z}));
    c.set("view_angle", json::Value::make_number(cam.view_angle));
    if (cam.parallel) c.set("parallel", json::Value::make_bool(true));
    root.set("camera", c);
    const RenderSettings& st = m.settings;
    json::Value r = json::Value::make_object();
    r.set("size", numbers({static_cast<double>(width), static_cast<double>(height)}));
    r.set("sample_distance", json::Value::make_number(st.sample_distance));
    r.set("subspace_length", json::Value::make_number(st.subspace_length));
    r.set("overlap", json::Value::make_string(overlap_name(st.overlap)));
    r.set("integrator", json::Value::make_string(integrator_name(st.integrator)));
    r.set("tolerance", json::Value::make_number(st.tolerance));
    r.set("termination", json::Value::make_number(st.termination));
    r.set("lut_size", json::Value::make_number(st.lut_size));
    r.set("preintegration_size", json::Value::make_number(st.preintegration_size));
    if (st.sample_array) r.set("sample_array", json::Value::make_bool(true));
    r.set("background", numbers({d.background[0], d.background[1], d.background[2]}));
    r.set("backend", json::Value::make_string(m.backend));
    root.set("render", r);
    return json::dump(root) + "\n";
}

void write_config(const std::string& path, const std::string& text, bool overwrite) {
    namespace fs = std::filesystem;
    if (fs::exists(path) && !overwrite) fail(path + ": exists; not overwriting it");
    const std::string tmp = path + ".tmp-mvr-view";
    {
        std::ofstream f(tmp, std::ios::binary);
        f << text;
        f.close();
        if (!f) {
            std::error_code ec;
            fs::remove(tmp, ec);
            fail(path + ": cannot write");
        }
    }
    std::error_code ec;
    fs::rename(tmp, path, ec);
    if (ec) {
        fs::remove(tmp, ec);
        fail(path + ": cannot write (" + ec.message() + ")");
    }
}

void VtkScene::build(vtkRenderer* ren, const std::vector<RenderVolume>& volumes) {
    if (ren_ && parts_.multi) ren_->RemoveVolume(parts_.multi);
    // The old mapper's textures and programs go with it (the window's context is current).
    if (ren_ && mapper_ && ren_->GetRenderWindow())
        mapper_->ReleaseGraphicsResources(ren_->GetRenderWindow());
    RenderSettings keep;
    int backend = vtkMvrSubspaceMapper::CPU;
    if (mapper_) {
        keep = mapper_->GetRenderSettings(1, 1);
        backend = mapper_->GetBackend();
    }
    mapper_ = vtkSmartPointer<vtkMvrSubspaceMapper>::New();
    mapper_->SetRenderSettings(keep);
    mapper_->SetBackend(backend);
    parts_ = vtkconv::make_vtk_volumes(volumes, mapper_);
    ren_ = ren;
    ren->AddVolume(parts_.multi);
}

void VtkScene::update(size_t i, const RenderVolume& v, bool visible) {
    vtkVolume* vol = parts_.volumes.at(i);
    vol->SetVisibility(visible ? 1 : 0);
    vtkconv::tf_to_vtk(v.tf, vol->GetProperty());
    auto m = vtkSmartPointer<vtkMatrix4x4>::New();
    vtkconv::mat_to_vtk(v.transform, m);
    vol->SetUserMatrix(m);
}

void VtkScene::settings(const RenderSettings& st, const std::string& backend) {
    mapper_->SetRenderSettings(st);
    if (backend == "gl")
        mapper_->SetBackendToGL();
    else if (backend == "auto")
        mapper_->SetBackendToAuto();
    else
        mapper_->SetBackendToCPU();
}

}  // namespace mvr::viewer
