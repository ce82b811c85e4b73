// The GLSL backend's programs: what a scene needs (ProgramPlan) and the fragment shader made
// from it by filling the slots of the templates in plugin/vtk/shaders/. Pure text, no GL, so
// the generated source can be checked without a context.
//
// The plan holds exactly the things that change the code: how many volumes are visible, and
// per volume its grid (scalar type -> texture format), interpolation and mask; per scene K
// and the overlap mode, which exist only when several volumes are visible. Everything else
// (camera, transforms, transfer functions, sample distance, termination) is a uniform or a
// texture, so changing it never builds a new program.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "plugin/core/grid.h"
#include "plugin/core/raycaster.h"

namespace mvr::gl {

// How a grid's voxels are stored in its 3D texture. 16-bit CT stays 16 bit (normalised,
// filtered by the texture unit; the shader multiplies by texel_to_stored to get the stored
// value back), 8-bit CT is held in 16 bits for filtering precision, 32-bit integers and
// doubles become 32-bit float, float stays float. Masks are R8 (mask_atlas.h).
enum class TexelFormat { R8, R8Snorm, R16, R16Snorm, R32F };
TexelFormat texel_format(ScalarType t);
// Stored value = texel value * texel_to_stored(t) for a grid of stored type t.
double texel_to_stored(ScalarType t);
const char* texel_format_name(TexelFormat f);

struct GridPlan {
    ScalarType type = ScalarType::Int16;
    // The grid holds NaN voxels (float data only): its samples interpolate the valid corners
    // by hand and are checked for no data. A float grid without NaN is filtered by the
    // texture unit like any other, with no per-sample check (the renderer scans it once).
    bool nan = false;
    bool operator==(const GridPlan& o) const { return type == o.type && nan == o.nan; }
};

struct VolumePlan {
    std::string name;    // for str() only: names are not in the source
    int grid = 0;        // index into ProgramPlan::grids
    bool linear = true;  // trilinear, or nearest voxel
    int mask_page = -1;  // atlas page of its mask; -1: no mask
    bool preintegrated = false;  // pre-integrated transfer function (segment end scalars)
    // Its TF reaches kStiffOpacity (tf_table.h): stiff samples are integrated over their
    // segments (volume.glsl stiff sections, model.glsl section stiff). Without, the program
    // has none of that code (on llvmpipe its mere presence costs: docs/integrators.md). A TF
    // edit across that opacity switches program (compiled once, then from the cache); any
    // other TF edit updates the tables only.
    bool stiff = false;
    bool operator==(const VolumePlan& o) const {
        return grid == o.grid && linear == o.linear && mask_page == o.mask_page &&
               preintegrated == o.preintegrated && stiff == o.stiff;
    }
};

// Scenes of more visible volumes than this get the generic program (shaders/generic.glsl):
// one loop over the volumes, their parameters in a texture, so that the source does not grow
// with their number; up to this many get a block of code per volume (constants inlined).
constexpr int kGenericVolumeCount = 6;

struct ProgramPlan {
    std::vector<GridPlan> grids;      // CT grids used by the volumes, one texture each
    int mask_pages = 0;               // mask atlas pages
    std::vector<VolumePlan> volumes;  // the visible, non-empty volumes, in order
    bool table_wrap = false;          // a transfer-function table is wider than a texture
    int subspace_length = 32;         // K: only in the code of multi-volume plans
    OverlapMode overlap = OverlapMode::Extinction;  // likewise
    // The generic program (several volumes only): the renderer sets it above
    // kGenericVolumeCount volumes (GlRenderer::set_generic_volume_count changes the count).
    bool generic = false;

    bool multi() const { return volumes.size() > 1; }
    bool is_generic() const { return multi() && generic; }
    // Some volume is pre-integrated: the program gets the table lookup (preintegration.glsl).
    // Some volume's stiff samples are integrated over their segments (VolumePlan::stiff).
    bool stiff() const;
    bool preintegration() const;
    // Equal plans give the same source (K and overlap only count for multi-volume plans).
    bool operator==(const ProgramPlan& o) const;
    bool operator!=(const ProgramPlan& o) const { return !(*this == o); }
    std::string str() const;
};

// The fragment shader of a plan. Throws mvr::Error for an empty plan and for template
// errors (a slot or placeholder left unfilled, a section that does not exist).
std::string fragment_source(const ProgramPlan& plan);

// 64-bit FNV-1a of the source: the program cache key.
uint64_t source_hash(const std::string& source);

// The embedded template files, by name (for tests and diagnostics).
std::vector<std::string> shader_file_names();
const std::string& shader_file(const std::string& name);

}  // namespace mvr::gl
