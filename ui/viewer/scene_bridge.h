// The one place where the viewer meets how a scene becomes settings and VTK objects: loading
// a scene (SceneDesc -> Scene), the RenderSettings and backend it asks for, and handing the
// edited volumes and settings to vtkMvrSubspaceMapper. When the scene's render settings or
// the mapper's inputs change shape, this file is what changes.
#pragma once

#include <vtkSmartPointer.h>

#include <string>
#include <vector>

#include "plugin/core/raycaster.h"
#include "plugin/core/volume.h"
#include "plugin/vtk/vtk_scene.h"
#include "ui/scene/scene.h"
#include "ui/viewer/view_model.h"

class vtkMvrSubspaceMapper;
class vtkRenderer;

namespace mvr::viewer {

// "default" (or empty) or anything `mvr render` takes. Throws mvr::Error "file:line: ...".
Scene load_viewer_scene(const std::string& path);
// The settings and backend ("cpu", "gl", "auto") the scene asks for.
RenderSettings scene_settings(const Scene& s);
std::string scene_backend(const Scene& s);

// The scene as edited, as a scene config `mvr render` reads: the original "data" (paths made
// absolute), every tissue with its edited transfer function inline, its world transform as a
// "matrix" and its visibility, the camera as an explicit pose, the settings and a `width` x
// `height` image. Fails (mvr::Error) for scenes whose volumes are not tissues (cubes, atlas).
std::string scene_config_json(const Scene& s, const ViewModel& m, const Camera& camera, int width,
                              int height);
// Writes `text` to `path` all or nothing (a temporary file renamed); refuses an existing file
// unless `overwrite`.
void write_config(const std::string& path, const std::string& text, bool overwrite);

// The volumes of one scene inside a renderer, one mapper port per volume.
class VtkScene {
  public:
    // Replaces what is in `ren` with `volumes` (ports in order).
    void build(vtkRenderer* ren, const std::vector<RenderVolume>& volumes);
    // Port i draws `v` (its transfer function and transform; the voxels are the ones built),
    // or nothing when !visible. A transfer-function edit changes the property only: the
    // mapper rebuilds its tables, never its program.
    void update(size_t i, const RenderVolume& v, bool visible);
    // backend: "cpu", "gl" or "auto".
    void settings(const RenderSettings& st, const std::string& backend);
    vtkMvrSubspaceMapper* mapper() const { return mapper_; }
    size_t size() const { return parts_.volumes.size(); }

  private:
    vtkSmartPointer<vtkMvrSubspaceMapper> mapper_;
    vtkconv::VtkVolumes parts_;
    vtkRenderer* ren_ = nullptr;
};

}  // namespace mvr::viewer
