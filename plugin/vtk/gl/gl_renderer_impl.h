// Internal to the GL backend (gl_renderer.cpp, gl_resources.cpp, gl_draw.cpp): what
// GlRenderer keeps on the GPU and the per-volume values its programs read. Not a public header.
#pragma once

#include <vtkOpenGLBufferObject.h>
#include <vtkOpenGLQuadHelper.h>
#include <vtkOpenGLRenderWindow.h>
#include <vtkOpenGLVertexArrayObject.h>
#include <vtkShaderProgram.h>
#include <vtkSmartPointer.h>
#include <vtkTextureObject.h>
#include <vtkWeakPointer.h>
#include <vtk_glew.h>  // before any other GL header

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "plugin/core/footprint.h"
#include "plugin/core/tf_table.h"
#include "plugin/vtk/gl/gl_renderer.h"
#include "plugin/vtk/gl/grid_pack.h"
#include "plugin/vtk/gl/mask_atlas.h"
#include "transfer_functions/preintegration.h"

namespace mvr::gl {

namespace detail {

// Programs of subsets of a scene's volumes (draw()): at most so many per scene, and so many
// built in one draw (a compile takes tens to hundreds of milliseconds on llvmpipe: a scene of
// many volumes gets its subset programs over its first frames, the largest groups first,
// instead of all of them in its first one).
constexpr int kMaxSubsetPrograms = 16;
constexpr int kSubsetCompilesPerDraw = 2;

// Optical depth that stands for an opaque sample (tf_table.h, as the CPU backend's).
constexpr double kTauMax = kOpaqueDepth;

// A volume's transfer-function table, laid out from the one every backend samples
// (sample_tf_table, plugin/core/tf_table.h): n entries over the TF's point range, entry =
// stored * scale + bias truncated and clamped. `main` holds r, g, b and the opacity of a
// full step ds; `aux` the opacity per unit distance and the optical depth of a full step;
// `prefix` the extinction integral for stiff samples (P as a float pair, opaque cells, a).
struct Table {
    int n = 1;
    float scale = 0, bias = 0.5f;
    // 4 floats per entry: main (r, g, b, alpha of ds), aux (a per u, tau of ds, 0, 0) and
    // depth (r, g, b, tau of ds): a volume without a mask reads only the depth row.
    std::vector<float> main, aux, depth, prefix;
    // Per node, for a stiff segment's entry into an opaque stretch without a search: the first
    // opaque cell at or after it (x; n: none) and the top of the last one at or before it
    // (y; -1: none); cell j (nodes j, j + 1) is opaque when a = 1 at both.
    std::vector<float> opaque_near;
    // Per node the colour-weighted integral Q (r, g, b) of the finite cells: a stiff
    // segment's colour dQ / dP.
    std::vector<float> qprefix;
    // Stiff entries (opacity >= kStiffOpacity): the least full-step opacity and depth among
    // them; a volume with none gets no stiff code.
    bool stiff = false;
    float alpha_stiff = 2, tau_stiff = 1e30f;
    float k = 0, k0 = 0;  // stored -> table coordinate
    // The rows in texture order: main, aux, depth, prefix, opaque neighbours, colour prefix.
    static constexpr int kRows = 6;
    std::array<const std::vector<float>*, kRows> rows() const {
        return {&main, &aux, &depth, &prefix, &opaque_near, &qprefix};
    }
};


Table build_table(const TransferFunction& tf, const Grid& g, double ds, int n);

struct Hasher {
    uint64_t h = 1469598103934665603ull;
    void bytes(const void* p, size_t n) {
        const auto* c = static_cast<const unsigned char*>(p);
        for (size_t i = 0; i < n; ++i) {
            h ^= c[i];
            h *= 1099511628211ull;
        }
    }
    void num(double v) { bytes(&v, sizeof v); }
};


// Everything a table depends on: a TF edit changes this key, and only the tables are redone.
uint64_t table_key(const RenderVolume& v, const RenderSettings& st);
// What a pre-integration table depends on: the TF (not the grid's rescale: the table is over
// rescaled scalars), the step and the entries per axis.
uint64_t preintegration_key(const RenderVolume& v, const RenderSettings& st);
bool is_preintegrated(const RenderVolume& v, const RenderSettings& st);
void col_major(const Mat4& m, float out[16]);
void to_float3(const double in[3], float out[3]);
unsigned gl_internal_format(TexelFormat f);
// An RGBA float 2D texture (tables, volume rows) with the given filter, clamped at its edges;
// its texels are written with Create2DFromRaw.
vtkSmartPointer<vtkTextureObject> float_texture_2d(vtkOpenGLRenderWindow* context, int filter);

// Per-volume uniform values, computed in prepare() (double precision), set in draw().
struct VolumeParams {
    Mat4 world_to_index;  // double: the rays' reference point is mapped on the host
    float index_mat[9];   // its linear part, column-major
    float lo[3], hi[3];
    float lut[4];
    int rows[6];  // first texture rows of Table::rows()
    // Stiff samples (tf_table.h): from this e.a on (alpha of ds with a mask, tau of ds
    // without one); stored -> table coordinate (k, k0), nodes, unit distance.
    bool stiff = false;
    float stiff_key = 2, stiff_alpha = 3e38f, stiff_tau = 3e38f;
    float stiff_table[4] = {0, 0, 1, 1};
    float unit = 1;
    int grid = 0, page = -1;
    bool linear = true;
    bool mask = false;
    float mask_lo[3] = {0, 0, 0}, mask_max[3] = {0, 0, 0}, mask_offset[3] = {0, 0, 0};
    // Pre-integrated volumes: the table in the atlas (x0, y0, n), the TF range with the
    // extinctions outside it, the colours outside it, stored -> rescaled.
    bool pre = false;
    float pre_table[4] = {0, 0, 1, 0}, pre_range[4] = {0, 0, 0, 0};
    float pre_lo[3] = {0, 0, 0}, pre_hi[3] = {0, 0, 0}, rescale[2] = {1, 0};
    BoxCorners corners;  // the marched box in world coordinates (the draw's footprint)
};

inline std::string uname(const char* base, size_t i) { return base + std::to_string(i); }

}  // namespace detail

using namespace detail;  // (the backend's own names, in its own files only)

struct GlRenderer::Impl {
    struct GridTex {
        std::shared_ptr<const Grid> grid;  // keeps the address unique while cached
        vtkSmartPointer<vtkTextureObject> tex;
        bool nan = false;  // holds NaN voxels (float data; scanned at upload)
        bool used = false;
    };
    struct Program {
        std::string source;
        std::unique_ptr<vtkOpenGLQuadHelper> quad;
        // The footprint's triangles (vertex buffer `footprint_vbo`) bound to this program's
        // attributes, made at its first draw.
        vtkSmartPointer<vtkOpenGLVertexArrayObject> footprint_vao;
    };

    vtkWeakPointer<vtkOpenGLRenderWindow> window;
    vtkOpenGLRenderWindow* context = nullptr;  // the window the resources below belong to

    std::map<const Grid*, GridTex> grids;
    GridPacker packer;  // many grids: their boxes packed into few (grid_pack.h)
    std::vector<const Grid*> grid_order;  // grid index in the plan -> cached grid

    // Mask atlas: the masks it holds (kept alive) with their sizes, its pages, placements.
    std::vector<std::pair<std::shared_ptr<const std::vector<uint8_t>>, std::array<int, 3>>>
        atlas_masks;
    std::vector<vtkSmartPointer<vtkTextureObject>> pages;
    AtlasLayout atlas;
    int mask_bits = 8, atlas_bits = 8;

    std::vector<uint64_t> table_keys;
    std::vector<Table> tables;
    std::vector<std::array<int, Table::kRows>> table_rows;
    vtkSmartPointer<vtkTextureObject> table_tex;
    int table_width = 1;

    // Pre-integration tables (distinct by key) packed side by side into one texture.
    struct PreTable {
        uint64_t key = 0;
        std::shared_ptr<const PreintegrationTable> table;
        int x0 = 0, y0 = 0;
    };
    std::vector<uint64_t> pre_keys;  // per prepared volume; 0: not pre-integrated
    std::vector<PreTable> pre_tables;
    std::vector<int> pre_index;  // per prepared volume: its entry in pre_tables, or -1
    vtkSmartPointer<vtkTextureObject> pre_tex;
    int pre_size[2] = {1, 1};

    std::unordered_map<uint64_t, Program> programs;
    Program* program = nullptr;
    ProgramPlan plan;
    // Several volumes: the programs of subsets of them (the plan with those volumes only), for
    // the tiles only they project to; made at the first draw that has such tiles.
    std::map<std::vector<int>, Program*> subsets;
    bool have_plan = false;
    std::string source;

    std::vector<VolumeParams> params;
    Vec3 scene_lo, scene_hi;  // world bounds of the prepared volumes
    RenderSettings settings;
    vtkSmartPointer<vtkTextureObject> no_depth;  // 1x1 stand-in when a view has no depth
    // Generic programs: the volumes' parameters, a row per volume (generic.glsl).
    vtkSmartPointer<vtkTextureObject> volume_tex;
    int generic_count = kGenericVolumeCount;
    // What draw() rasterises: the tiles the volumes project to (footprint.h), as triangles
    // with the quad helper's attributes (NDC position, viewport texture coordinate).
    vtkSmartPointer<vtkOpenGLBufferObject> footprint_vbo;
    GlCounters counters;

    void release_data(vtkWindow* win);
    void release_all(vtkWindow* win);
    void bind_context(vtkOpenGLRenderWindow* win);
    void upload_grid(GridTex& g);
    void update_masks(const std::vector<const RenderVolume*>& vols);
    void update_tables(const std::vector<const RenderVolume*>& vols, const RenderSettings& st);
    void update_preintegration(const std::vector<const RenderVolume*>& vols,
                               const RenderSettings& st);
    void select_program();
    Program* program_for(const ProgramPlan& p, std::string* source_out, int* compiles);

    // ---- draw() (gl_draw.cpp) ------------------------------------------------------------
    // What each program draws. One volume: its program over the tiles it projects to. Several:
    // the footprint's tiles grouped by the volumes whose outlines meet them (a ray there meets
    // no other volume), each group drawn with the program of just those volumes where that is
    // fewer than the scene's: one volume's tiles with its one-volume program, two overlapping
    // volumes' tiles with a program of those two. The code for the others (their set-up, and
    // with one volume left the selector, the sample array and the overlap sections) cannot be
    // needed there, and on llvmpipe a fragment runs all of its program's code. The groups'
    // tiles are disjoint, so each pixel is drawn once. Subset programs have at most the
    // generic program's threshold of volumes (per-volume uniforms); a scene gets at most
    // kMaxSubsetPrograms of them, at most kSubsetCompilesPerDraw new ones a draw, the groups
    // with the most pixels first; other groups run the scene's program.
    struct Pass {
        Program* program;
        std::vector<int> volumes;  // a subset pass's volumes; empty: the scene's program
        std::vector<ScreenRect> rects;
        GLint first = 0, count = 0;
    };
    // The camera frame as RayGenerator builds it (double precision, then float uniforms), and
    // the reference sample (raycast_fs.glsl): k_ref = the last sample before the scene's
    // centre along the view, t_ref = k_ref ds in double. The shader counts t and k from it.
    struct ViewFrame {
        Vec3 fwd, right, up;
        double half_w = 1, half_h = 1;
        double t_ref = 0;
        Vec3 ref;
    };
    // The textures of a draw (grids, mask pages, tables, depth, volume rows): each on its own
    // unit, for every pass, with its sampler's name.
    struct Bindings {
        std::vector<vtkTextureObject*> active;
        std::vector<std::pair<std::string, int>> samplers;
        void bind(vtkTextureObject* t, const std::string& name) {
            t->Activate();
            active.push_back(t);
            samplers.emplace_back(name, t->GetTextureUnit());
        }
    };
    ViewFrame view_frame(const GlView& view) const;
    std::vector<Pass> plan_passes(const GlView& view);
    std::vector<float> pass_vertices(std::vector<Pass>& passes, const GlView& view);
    void bind_textures(const GlView& view, Bindings& b);
    void write_volume_rows(const Vec3& ref, Bindings& b);
    void set_uniforms(vtkShaderProgram* prog, const std::vector<int>& subset, const ViewFrame& f,
                      const GlView& view, const Bindings& b, float ndc[16]);
    void draw_passes(const std::vector<Pass>& passes, const std::vector<float>& verts, const ViewFrame& f,
                     const GlView& view, const Bindings& b, float ndc[16]);

    // ---- prepare() (gl_renderer.cpp) ---------------------------------------------------------
    std::vector<const RenderVolume*> fit_texture_units(std::vector<const RenderVolume*> vols, GLint units);
    void upload_grids(const std::vector<const RenderVolume*>& vols, ProgramPlan& plan,
                      std::map<const Grid*, int>& grid_index);
    VolumeParams volume_params(const RenderVolume& v, size_t i, VolumePlan& vp, size_t& mask_i);
};

}  // namespace mvr::gl
