// The GLSL backend of mvr: the subspace ray caster of plugin/core as a fragment program run
// over a viewport of a VTK OpenGL render window. It keeps on the GPU what the volumes need
// and re-uploads only what changed:
//   - one 3D texture per CT grid, 8/16 bit as stored (normalised formats, the shader scales
//     back to stored values), keyed by the Grid; volumes sharing a Grid share the texture;
//   - masks (8 bit, filtered) packed into atlas pages (mask_atlas.h): one texture unit per
//     page, not per volume;
//   - all transfer-function tables in one float texture, rows per volume; a TF edit rewrites
//     the table and one uniform, never the program;
//   - programs (shader_source.h) cached by the hash of their source; a new plan builds one.
// Numerical results follow plugin/core/raycaster.h sample for sample (same positions, same
// partial segment lengths, same tables, same compositing); what differs is float
// arithmetic and the texture unit's filtering (docs/gl_backend.md).
//
// Needs the window's context current (inside a VTK render, or after MakeCurrent()). Errors
// are mvr::Error exceptions; the caller (the mapper) reports them and draws nothing.
#pragma once

#include <vtkOpenGLState.h>

#include <memory>
#include <string>
#include <vector>

#include "plugin/base/math.h"
#include "plugin/core/camera.h"
#include "plugin/core/image.h"
#include "plugin/core/raycaster.h"
#include "plugin/core/volume.h"
#include "plugin/vtk/gl/shader_source.h"

class vtkOpenGLRenderWindow;
class vtkTextureObject;
class vtkWindow;

namespace mvr::gl {

// Where and how to draw: the camera, the viewport in window pixels, and optionally the depth
// of opaque geometry over the viewport with the matrix that takes NDC back to world.
struct GlView {
    Camera camera;
    int origin[2] = {0, 0};  // window pixel of the viewport's lower left corner
    int size[2] = {0, 0};
    vtkTextureObject* depth = nullptr;  // viewport-sized depth texture, or none
    Mat4 ndc_to_world;                  // inverse composite projection (with depth only)
};

// What the backend did so far; tests assert on it (a TF edit uploads a table, never compiles).
struct GlCounters {
    int compiles = 0;       // programs of the scenes' plans built: sources not in the cache
    int subset_compiles = 0;  // programs of subsets of the volumes built (for the tiles only they project to)
    int cache_hits = 0;     // prepares that changed program and found it in the cache
    int grid_uploads = 0;   // CT grids uploaded
    // The last prepare(): grids whose boxes went into packed grids (more distinct grids than
    // texture units, grid_pack.h), and the packed grids made of them (0, 0: none packed).
    int packed_sources = 0, packed_grids = 0;
    int mask_uploads = 0;   // mask atlases built
    int table_uploads = 0;  // transfer-function table textures written
    int preintegration_builds = 0;  // pre-integration tables computed (TF, step or size changed)
    int draws = 0;
    // The last draw: fragments run (the tiles the volumes project to) and the viewport's pixels;
    // of the fragments, those a program of fewer volumes than the scene's ran (tiles that only
    // some of the volumes project to: the others' code, where it cannot be needed, left out).
    long long pixels_drawn = 0, viewport_pixels = 0, pixels_subset = 0;
    std::string str() const;
};

// The integrators the GL programs implement: exponential and pre-integrated segments. The
// CLI and the mapper render the others (trapezoid, adaptive) on the CPU; prepare() refuses them.
bool supports_integrator(Integrator i);

// The window's GL state for drawing premultiplied colour over what the framebuffer holds
// (C + (1 - A) dst) with no depth test and no depth writes, for as long as it lives; the state
// before comes back when it goes. Both the volumes' draw and the mapper's image use it.
class PremultipliedOver {
  public:
    explicit PremultipliedOver(vtkOpenGLRenderWindow* win);

  private:
    vtkOpenGLState::ScopedglEnableDisable blend_, depth_test_;
    vtkOpenGLState::ScopedglBlendFuncSeparate func_;
    vtkOpenGLState::ScopedglDepthMask mask_;
};

class GlRenderer {
  public:
    GlRenderer();
    ~GlRenderer();
    GlRenderer(const GlRenderer&) = delete;
    GlRenderer& operator=(const GlRenderer&) = delete;

    // Makes everything the next draw() needs resident and picks the program. Volumes with an
    // empty crop box are left out (no code, no texture). Cheap when nothing changed. A Grid is
    // recognised by its address (the renderer keeps it alive while it is cached); call
    // invalidate() after changing voxels in place.
    void prepare(vtkOpenGLRenderWindow* win, const std::vector<RenderVolume>& volumes,
                 const RenderSettings& settings);
    // Draws the prepared volumes over the viewport of the framebuffer bound for drawing,
    // premultiplied and blended over what is there. Nothing when prepare() found no volume.
    void draw(const GlView& view);
    // prepare() + draw() into a float RGBA target of settings.width x settings.height, read
    // back: premultiplied linear RGBA, row 0 at the top, like render_cpu's image. For tests,
    // benchmarks and headless use; `seconds` (optional) gets the time of the draw alone.
    Image render_image(vtkOpenGLRenderWindow* win, const std::vector<RenderVolume>& volumes,
                       const Camera& camera, const RenderSettings& settings,
                       double* seconds = nullptr);

    bool has_volumes() const;
    const GlCounters& counters() const;
    const ProgramPlan& plan() const;    // of the last prepare()
    const std::string& source() const;  // fragment source of the last prepare() ("" if none)
    void invalidate();                  // forget uploaded data (not the programs)
    // Bits per mask texel: 8 (default, R8) or 16 (R16: twice the memory, no rounding of the
    // filtered mask fraction to 1/255). Takes effect at the next prepare().
    void set_mask_bits(int bits);
    int mask_bits() const;
    // Scenes of more visible volumes than this get the generic program (one loop over the
    // volumes, shader_source.h); default kGenericVolumeCount. Takes effect at the next
    // prepare(); tests set 1 to run small scenes through the generic program.
    void set_generic_volume_count(int n);
    int generic_volume_count() const;
    void release(vtkWindow* win);  // free every GL resource (the window is going away)

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// True when this process can open an OpenGL context through X: DISPLAY is set, the X server
// answers (retried for two seconds: Xvfb refuses connections while it resets) and has GLX.
// Debian's VTK aborts the process without an X display, so ask this before making a render
// window. The first successful connection stays open for the life of the process, so that
// the server cannot reset between this check and VTK's own connection. `why` says what is
// missing.
bool gl_context_available(std::string* why = nullptr);

}  // namespace mvr::gl
