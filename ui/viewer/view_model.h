// What the viewer's panels edit: per tissue visibility, opacity scale, tint, transform and
// transfer function (TfEditModel), one explode/overlap factor for all tissues, and the render
// settings. Built from a RenderPlan's volumes; gives the volumes as they are to be drawn. No
// VTK, no ImGui.
#pragma once

#include <string>
#include <vector>

#include "plugin/core/raycaster.h"
#include "plugin/core/volume.h"
#include "ui/viewer/histogram.h"
#include "ui/viewer/tf_edit.h"

namespace mvr::viewer {

struct TissueEdit {
    std::string name;
    bool visible = true;
    float opacity_scale = 1.0f;          // times every opacity point (clamped to 1)
    float tint[3] = {1.0f, 1.0f, 1.0f};  // times every colour stop
    float translate[3] = {0, 0, 0};      // mm, after the scene's own transform
    float rotate[3] = {0, 0, 0};         // degrees about x, y, z through the volume's centre
    std::string preset;                  // the last preset chosen ("" none)
    TfEditModel tf;
    Histogram hist;
};

// Everything the panels edit except the transfer functions (those have their own history in
// TfEditModel): what the viewer's undo restores.
struct PanelState {
    struct Tissue {
        bool visible = true;
        float opacity_scale = 1, tint[3] = {1, 1, 1}, translate[3] = {0, 0, 0},
              rotate[3] = {0, 0, 0};
    };
    std::vector<Tissue> tissues;
    float explode = 0;
    RenderSettings settings;
    std::string backend;
    bool operator==(const PanelState& o) const;
    bool operator!=(const PanelState& o) const { return !(*this == o); }
};

class ViewModel {
  public:
    // The plan's volumes and settings; histograms with `bins` bins (0: none, for tests).
    void reset(const std::vector<RenderVolume>& volumes, const RenderSettings& settings,
               const std::string& backend, int bins = 256);

    size_t size() const { return base_.size(); }
    const RenderVolume& base(size_t i) const { return base_[i]; }

    std::vector<TissueEdit> tissues;
    // 0: as loaded; > 0: each tissue's centre moves away from the centre of all by this
    // fraction of its offset (1: twice as far); -1: every centre on the common centre, the
    // tissues overlapping. Range [-1, 3].
    float explode = 0.0f;
    RenderSettings settings;
    std::string backend = "cpu";

    // World transform of tissue i: explode and the panel's translate/rotate after the
    // scene's transform.
    Mat4 transform(size_t i) const;
    TransferFunction tf(size_t i) const;  // the editor's function, scaled and tinted
    RenderVolume volume(size_t i) const;  // base volume with transform(i) and tf(i)
    std::vector<RenderVolume> visible_volumes() const;
    PanelState panel() const;
    void set_panel(const PanelState& p);  // a state of this scene (same tissue count)
    // Centre of tissue i as loaded, and of all tissues (world).
    Vec3 center(size_t i) const;
    Vec3 center_all() const { return center_all_; }

  private:
    std::vector<RenderVolume> base_;
    Vec3 center_all_{0, 0, 0};
};

}  // namespace mvr::viewer
