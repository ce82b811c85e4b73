#include "ui/viewer/scene_bridge.h"

#include <vtkMatrix4x4.h>
#include <vtkMultiVolume.h>
#include <vtkRenderer.h>
#include <vtkVolume.h>
#include <vtkVolumeProperty.h>

#include "plugin/vtk/vtkMvrSubspaceMapper.h"
#include "plugin/vtk/vtk_convert.h"

namespace mvr::viewer {

Scene load_viewer_scene(const std::string& path) {
    return build_scene(load_scene_desc(path.empty() ? "default" : path));
}

RenderSettings scene_settings(const Scene& s) { return s.plan.settings; }
std::string scene_backend(const Scene& s) { return s.desc.backend; }

void VtkScene::build(vtkRenderer* ren, const std::vector<RenderVolume>& volumes) {
    if (ren_ && parts_.multi) ren_->RemoveVolume(parts_.multi);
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
