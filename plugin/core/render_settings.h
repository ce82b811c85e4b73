// The render settings' one home: what each setting means, its default (the member
// initialisers of RenderSettings) and its rule (RenderSettings::problem()). Every renderer
// (the CPU ray caster, the GLSL backend, the reference) takes a RenderSettings and validates
// it; the scene config and the command line fill a RenderSettingsInput, whose unset fields
// keep the default, and it is resolved into RenderSettings once (ui/scene build_scene). The
// VTK mapper keeps its settings as VTK properties and hands them over whole
// (vtkMvrSubspaceMapper::SetRenderSettings / GetRenderSettings).
#pragma once

#include <optional>
#include <string>

namespace mvr {

enum class OverlapMode { Sequential, Weighted, Extinction };
const char* overlap_name(OverlapMode m);
bool parse_overlap(const std::string& s, OverlapMode* out);

// How the ray integral is approximated between samples (docs/integrators.md):
// - exponential: one classified sample per step, alpha = 1 - exp(-sigma ds) over the segment
//   the sample owns (the default; a midpoint rule: second order for a smooth TF, first order
//   at a step in the TF);
// - preintegrated: every volume pre-integrated (RenderVolume::preintegrated turns it on per
//   volume): each segment looked up by the scalars at its two ends;
// - trapezoid: the optical depth of each segment by the trapezoid rule over its two ends;
// - adaptive: error-controlled steps (RenderSettings::tolerance) instead of the fixed grid.
// Segment rules (preintegrated, trapezoid) use the same samples and segments as exponential:
// sample k owns [t_k - ds/2, t_k + ds/2] clipped to the volume, and its front and back
// scalars are taken at that segment's ends.
enum class Integrator { Exponential, Preintegrated, Trapezoid, Adaptive };
const char* integrator_name(Integrator i);
bool parse_integrator(const std::string& s, Integrator* out);

// The ranges of the rules below, for setters that clamp (the VTK mapper's).
struct SettingLimits {
    static constexpr int kMaxImageSize = 16384;
    static constexpr int kMaxSubspace = 4096;
    static constexpr int kMinTable = 2, kMaxTable = 1 << 20;
    static constexpr int kMinPreintegration = 2, kMaxPreintegration = 4096;
    static constexpr int kMaxThreads = 1024;
};

struct RenderSettings {
    int width = 512, height = 512;
    double sample_distance = 1.0;  // ds, world units (mm); a scene's default: half its finest voxel
    int subspace_length = 32;      // K, samples per subspace
    OverlapMode overlap = OverlapMode::Extinction;
    double termination = 0.99;  // stop a ray when its opacity reaches this
    int threads = 0;            // 0: all hardware threads
    int lut_size = 4096;        // transfer-function table entries per volume
    Integrator integrator = Integrator::Exponential;
    // Adaptive integrator: the largest error (linear RGBA, per pixel) the user accepts.
    double tolerance = 1e-3;
    int preintegration_size = 256;  // pre-integration table entries per axis
    // CPU: the paper's method for every ray, subspaces of K samples with a sample array where
    // volumes overlap. Off (the default): rays are traced in packets (one ray per vector
    // lane) where the scene allows it (exponential integrator, every volume on the vector
    // path, one voxel type), which combine the samples of one point at once by the overlap
    // mode, with no array and no K; other scenes go ray by ray through subspaces. The picture
    // is the same either way. The GLSL backend always uses the sample array (combining per
    // step in registers measured no faster on llvmpipe).
    bool sample_array = false;

    // The first setting out of range, named by its key in the scene config ("size",
    // "sample_distance", "subspace_length", "termination", "threads", "lut_size",
    // "tolerance", "preintegration_size"), with what is wrong ("must be ..., got ...").
    struct Problem {
        std::string key, message;
        std::string str() const { return key + " " + message; }
    };
    std::optional<Problem> problem() const;
    // Fails (mvr::Error, "`who`: render setting <key> <message>") where problem() finds one:
    // the check every renderer runs before it renders.
    void validate(const std::string& who = "render") const;
};

// Render settings as a scene config or a command line gives them: a field that is not set
// keeps RenderSettings' default.
struct RenderSettingsInput {
    std::optional<int> width, height;
    std::optional<double> sample_distance;
    std::optional<int> subspace_length;
    std::optional<OverlapMode> overlap;
    std::optional<double> termination;
    std::optional<int> threads;
    std::optional<int> lut_size;
    std::optional<Integrator> integrator;
    std::optional<double> tolerance;
    std::optional<int> preintegration_size;
    std::optional<bool> sample_array;

    // The fields set in `later` replace these (the command line over the scene config).
    void merge(const RenderSettingsInput& later);
    // `base` with the set fields laid over it, unchecked.
    RenderSettings over(RenderSettings base) const;
    // The settings to render with: the set fields over the defaults, where no sample distance
    // is set `default_sample_distance` (when > 0: a scene's, from its CT); validated (fails
    // with the key of the bad value).
    RenderSettings resolve(double default_sample_distance = 0) const;
    // The problem of the set fields over the defaults (see RenderSettings::problem()): what a
    // parser reports at the place the value came from.
    std::optional<RenderSettings::Problem> problem() const { return over(RenderSettings{}).problem(); }
};

}  // namespace mvr
