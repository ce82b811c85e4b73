// Scenes: a JSON config (sample_configs/*.json) becomes a typed SceneDesc, then a Scene:
// loaded data, tissue volumes, camera, render settings and the RenderPlan that says what is
// rendered and what was left out, and why.
#pragma once

#include <array>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "loaders/image_io.h"
#include "loaders/phantom/phantom.h"
#include "plugin/core/camera.h"
#include "plugin/core/raycaster.h"
#include "plugin/core/volume.h"
#include "transfer_functions/transfer_function.h"

namespace mvr {

struct TransformDesc {
    bool has_matrix = false;
    Mat4 matrix;                 // "matrix": 16 numbers, row-major; used as given
    Vec3 translate{0, 0, 0};     // "translate": [x, y, z] mm
    Vec3 scale{1, 1, 1};         // "scale": s or [sx, sy, sz]
    double rotate_degrees = 0;   // "rotate": {"axis": [x,y,z], "degrees": d}
    Vec3 rotate_axis{0, 0, 1};
    bool has_center = false;     // "center": rotation/scale centre; default: the volume's centre
    Vec3 center;
    // translate * (centre) * rotate * scale * (-centre), or the matrix.
    Mat4 to_matrix(Vec3 volume_center) const;
};

struct TissueDesc {
    std::string name;
    std::vector<int> labels;     // empty (and no label_names): the whole CT, no mask
    std::vector<std::string> label_names;  // resolved against the label descriptions
    int line = 0;                // where the tissue is defined in the config
    TransferFunction tf;
    std::string tf_source;       // "preset:ct-bone", a file, or "inline"
    TransformDesc transform;
    bool visible = true;
    Interpolation interpolation = Interpolation::Linear;
    bool preintegrated = false;  // pre-integrated transfer function for this tissue
};

struct CubesDesc {
    int count = 2;
    int size = 100;     // voxels per edge (1 mm spacing)
    double gap = 0.0;   // distance between neighbours along the diagonal, in cube sizes;
                        // negative overlaps (-0.5: 50% overlap)
    std::vector<std::array<double, 3>> colors;
};

struct DataDesc {
    enum class Kind { Phantom, Files, Cubes };
    Kind kind = Kind::Phantom;
    PhantomOptions phantom;
    std::string ct, labels, label_names;  // absolute paths (resolved against the config)
    StackOptions stack;
    CubesDesc cubes;
    // "atlas": {"parcels": N}: one volume per label (per parcel of a label when N > 1)
    // instead of the tissue table.
    int atlas_parcels = 0;
};

struct CameraDesc {
    std::string view = "anterior";  // anterior posterior left right superior inferior
    double azimuth = 0, elevation = 0, roll = 0, zoom = 1.0, view_angle = 30.0;
    bool parallel = false;
    bool explicit_pose = false;  // position/focal_point/view_up given
    Vec3 position, focal_point, view_up{0, 0, 1};
};

struct SceneDesc {
    std::string file;  // the config, or "<default>"
    DataDesc data;
    bool tissues_given = false;
    std::vector<TissueDesc> tissues;
    // "tissues": "auto" (also the default for a label map and no "tissues"): the labels are
    // grouped into muscle, bone, organs, ... by data/label_groups.tsv at build time.
    // "tissues": {"auto": true, "move": {"LABEL": "GROUP"}} moves labels (name or value).
    bool tissues_auto = false;
    std::map<std::string, std::string> auto_moves;
    int tissues_line = 0;
    CameraDesc camera;
    // What the config set (and the command line, merged over it); build_scene resolves it
    // into RenderPlan::settings, the scene's default step being half its CT's finest voxel.
    RenderSettingsInput render;
    std::array<float, 3> background{0, 0, 0};
    std::string backend = "cpu";
};

// Parses a scene config. Errors: "file:line: message" (unknown keys, wrong types, missing
// files, bad transfer functions).
SceneDesc parse_scene(const std::string& path);
// The embedded default scene: the pelvis phantom, tissues muscle/bone/organs with presets.
SceneDesc default_scene();
// "default" -> default_scene(), else parse_scene(path).
SceneDesc load_scene_desc(const std::string& path_or_default);
// A scene from files alone (`mvr render --ct CT --labels LABELS`): automatic tissues when a
// label map is given, else the CT with "ct-bone". label_names may be "" or a built-in name
// ("totalsegmentator"). Paths are made absolute; missing files fail naming them.
SceneDesc scene_from_files(const std::string& ct, const std::string& labels,
                           const std::string& label_names);
// The config that reproduces a scene made by scene_from_files (data, automatic tissues,
// camera view and angles); `render_json` is the "render" object's text ("" for none).
std::string scene_files_json(const SceneDesc& d, const std::string& render_json);
// The six standard views, for messages: "anterior, posterior, left, right, superior, inferior".
bool is_standard_view(const std::string& view);

// What the render plan says about one tissue volume.
struct PlanEntry {
    std::string name;
    bool kept = false;
    std::string reason;       // why it was left out
    std::vector<int> labels;
    std::vector<int> absent_labels;
    size_t label_voxels = 0;
    IndexBox crop;
    size_t mask_bytes = 0;
    Vec3 world_lo, world_hi;
    std::string tf_source;
};

struct RenderPlan {
    std::vector<RenderVolume> volumes;  // what is rendered, in order
    std::vector<PlanEntry> entries;     // every tissue, kept or not
    std::vector<std::string> notes;     // loader notes, unassigned labels, ...
    std::vector<std::string> grouping;  // automatic tissues: which label went where and why
    std::vector<std::pair<std::string, std::string>> overlaps;  // pairs of overlapping boxes
    size_t ct_bytes = 0, label_bytes = 0, mask_bytes = 0, table_bytes = 0;  // table_bytes: TF tables and bricks
    std::string ct_description;
    RenderSettings settings;
    std::string backend = "cpu";  // the config's render.backend
    std::string str() const;  // the `mvr plan` report
};

struct Scene {
    SceneDesc desc;
    std::shared_ptr<const Grid> ct;
    RenderPlan plan;
    Camera camera;
};

using LoadProgress = std::function<void(const std::string& stage, double fraction)>;

// Loads the data, splits the tissues, builds the plan and the camera.
Scene build_scene(const SceneDesc& desc, const LoadProgress& progress = {});

// Renders a built scene with the CPU backend.
Image render_scene(const Scene& scene, RenderStats* stats = nullptr,
                   const RenderProgress& progress = {});

// The camera for a scene: explicit pose, or fitted to the kept volumes' world bounds.
Camera scene_camera(const CameraDesc& c, const std::vector<RenderVolume>& volumes,
                    double aspect = 1.0);

}  // namespace mvr
