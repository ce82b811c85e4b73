#include "plugin/vtk/gl/gl_renderer.h"

#include "plugin/core/tf_table.h"

#include <vtkOpenGLBufferObject.h>
#include <vtkOpenGLFramebufferObject.h>
#include <vtkOpenGLQuadHelper.h>
#include <vtkOpenGLRenderWindow.h>
#include <vtkOpenGLShaderCache.h>
#include <vtkOpenGLState.h>
#include <vtkOpenGLVertexArrayObject.h>
#include <vtkShaderProgram.h>
#include <vtkSmartPointer.h>
#include <vtkTextureObject.h>
#include <vtkWeakPointer.h>
#include <vtk_glew.h>  // before any other GL header

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <unordered_map>

#include "plugin/base/error.h"
#include "plugin/core/footprint.h"
#include "plugin/vtk/gl/mask_atlas.h"
#include "plugin/vtk/gl/grid_pack.h"
#include "transfer_functions/preintegration.h"

namespace mvr::gl {

std::string GlCounters::str() const {
    return std::to_string(compiles) + " program(s) compiled" +
           (subset_compiles > 0 ? " (and " + std::to_string(subset_compiles) + " of subsets of the volumes)" : std::string()) +
           ", " + std::to_string(cache_hits) +
           " cache hit(s), " + std::to_string(grid_uploads) + " grid upload(s)" +
           (packed_sources > 0 ? " (the last prepare packed " + std::to_string(packed_sources) +
                                     " grids into " + std::to_string(packed_grids) + ")"
                               : std::string()) +
           ", " +
           std::to_string(mask_uploads) + " mask atlas build(s), " + std::to_string(table_uploads) +
           " table upload(s), " + std::to_string(preintegration_builds) +
           " pre-integration table build(s), " + std::to_string(draws) + " draw(s)" +
           (viewport_pixels > 0
                ? ", the last over " + std::to_string(pixels_drawn * 100 / viewport_pixels) +
                      "% of the viewport (the tiles the volumes project to)" +
                      (pixels_subset > 0 && pixels_drawn > 0
                           ? ", " + std::to_string(pixels_subset * 100 / pixels_drawn) +
                                 "% of that by programs of fewer volumes (the volumes a tile's rays can meet)"
                           : std::string())
                : std::string());
}

namespace {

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

Table build_table(const TransferFunction& tf, const Grid& g, double ds, int n) {
    const TfTable s = sample_tf_table(tf, g.rescale_slope, g.rescale_intercept, ds, n);
    Table t;
    t.n = s.n;
    t.main.resize(static_cast<size_t>(t.n) * 4);
    t.aux.assign(static_cast<size_t>(t.n) * 4, 0.0f);
    t.depth.resize(static_cast<size_t>(t.n) * 4);
    t.prefix.resize(static_cast<size_t>(t.n) * 4);
    t.opaque_near.assign(static_cast<size_t>(t.n) * 4, 0.0f);
    t.qprefix.assign(static_cast<size_t>(t.n) * 4, 0.0f);
    for (int i = 0; i < t.n; ++i) {
        t.main[i * 4 + 0] = s.r[i];
        t.main[i * 4 + 1] = s.g[i];
        t.main[i * 4 + 2] = s.b[i];
        t.main[i * 4 + 3] = s.alpha[i];
        t.aux[i * 4 + 0] = static_cast<float>(s.opacity[i]);
        t.aux[i * 4 + 1] = s.tau[i];
        for (int c = 0; c < 3; ++c) t.depth[i * 4 + c] = t.main[i * 4 + c];
        t.depth[i * 4 + 3] = s.tau[i];
        const float hi = static_cast<float>(s.prefix[i]);
        t.prefix[i * 4 + 0] = hi;
        t.prefix[i * 4 + 1] = static_cast<float>(s.prefix[i] - hi);
        t.prefix[i * 4 + 2] = static_cast<float>(s.opaque[i]);
        t.prefix[i * 4 + 3] = static_cast<float>(s.opacity[i]);
        t.qprefix[i * 4 + 0] = static_cast<float>(s.qr[i]);
        t.qprefix[i * 4 + 1] = static_cast<float>(s.qg[i]);
        t.qprefix[i * 4 + 2] = static_cast<float>(s.qb[i]);
        t.opaque_near[i * 4 + 0] = static_cast<float>(s.next_opaque[i]);
        t.opaque_near[i * 4 + 1] = static_cast<float>(s.prev_opaque[i]);
    }
    t.stiff = s.any_stiff;
    t.alpha_stiff = s.alpha_stiff;
    t.tau_stiff = s.tau_stiff;
    if (t.n > 1) {
        t.scale = static_cast<float>(s.k);
        t.bias = static_cast<float>(s.k0 + 0.5);
        t.k = static_cast<float>(s.k);
        t.k0 = static_cast<float>(s.k0);
    }
    return t;
}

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
uint64_t table_key(const RenderVolume& v, const RenderSettings& st) {
    Hasher h;
    const std::string tf = v.tf.cache_key();
    h.bytes(tf.data(), tf.size());
    h.num(st.sample_distance);
    h.num(st.lut_size);
    h.num(v.grid->rescale_slope);
    h.num(v.grid->rescale_intercept);
    return h.h;
}

// What a pre-integration table depends on: the TF (not the grid's rescale: the table is over
// rescaled scalars), the step and the entries per axis.
uint64_t preintegration_key(const RenderVolume& v, const RenderSettings& st) {
    Hasher h;
    const std::string tf = v.tf.cache_key();
    h.bytes(tf.data(), tf.size());
    h.num(st.sample_distance);
    h.num(st.preintegration_size);
    return h.h;
}

bool is_preintegrated(const RenderVolume& v, const RenderSettings& st) {
    return v.preintegrated || st.integrator == Integrator::Preintegrated;
}

void col_major(const Mat4& m, float out[16]) {
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) out[c * 4 + r] = static_cast<float>(m(r, c));
}

void to_float3(const double in[3], float out[3]) {
    for (int a = 0; a < 3; ++a) out[a] = static_cast<float>(in[a]);
}

unsigned gl_internal_format(TexelFormat f) {
    switch (f) {
        case TexelFormat::R8:
            return GL_R8;
        case TexelFormat::R8Snorm:
            return GL_R8_SNORM;
        case TexelFormat::R16:
            return GL_R16;
        case TexelFormat::R16Snorm:
            return GL_R16_SNORM;
        case TexelFormat::R32F:
            return GL_R32F;
    }
    return GL_R32F;
}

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

std::string uname(const char* base, size_t i) { return base + std::to_string(i); }

}  // namespace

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
};

void GlRenderer::Impl::release_data(vtkWindow* win) {
    for (auto& kv : grids)
        if (kv.second.tex && win) kv.second.tex->ReleaseGraphicsResources(win);
    grids.clear();
    grid_order.clear();
    packer.clear();
    for (auto& p : pages)
        if (p && win) p->ReleaseGraphicsResources(win);
    pages.clear();
    atlas_masks.clear();
    atlas = AtlasLayout{};
    if (table_tex && win) table_tex->ReleaseGraphicsResources(win);
    table_tex = nullptr;
    table_keys.clear();
    tables.clear();
    table_rows.clear();
    if (pre_tex && win) pre_tex->ReleaseGraphicsResources(win);
    pre_tex = nullptr;
    pre_keys.clear();
    pre_tables.clear();
    pre_index.clear();
}

void GlRenderer::Impl::release_all(vtkWindow* win) {
    release_data(win);
    for (auto& kv : programs) {
        if (kv.second.quad && win) kv.second.quad->ReleaseGraphicsResources(win);
        if (kv.second.footprint_vao && win) kv.second.footprint_vao->ReleaseGraphicsResources();
    }
    programs.clear();
    program = nullptr;
    subsets.clear();
    have_plan = false;
    source.clear();
    if (no_depth && win) no_depth->ReleaseGraphicsResources(win);
    no_depth = nullptr;
    if (volume_tex && win) volume_tex->ReleaseGraphicsResources(win);
    volume_tex = nullptr;
    if (footprint_vbo && win) footprint_vbo->ReleaseGraphicsResources();
    footprint_vbo = nullptr;
    context = nullptr;
}

void GlRenderer::Impl::bind_context(vtkOpenGLRenderWindow* win) {
    if (context == win && window) return;
    // Another window (or the old one is gone): GL objects of one context mean nothing in
    // another. Free them where the old window still exists, forget them otherwise.
    release_all(window ? static_cast<vtkWindow*>(window.GetPointer()) : nullptr);
    window = win;
    context = win;
}

void GlRenderer::Impl::upload_grid(GridTex& g) {
    const Grid& grid = *g.grid;
    const int max3d = vtkTextureObject::GetMaximumTextureSize3D(context);
    for (int a = 0; a < 3; ++a)
        if (grid.dims[a] > max3d)
            fail("GL backend: a grid of " + std::to_string(grid.dims[0]) + "x" +
                 std::to_string(grid.dims[1]) + "x" + std::to_string(grid.dims[2]) +
                 " voxels exceeds this GL's 3D texture size (" + std::to_string(max3d) +
                 "); use the CPU backend");
    TexelFormat f = texel_format(grid.type);
    auto tex = vtkSmartPointer<vtkTextureObject>::New();
    tex->SetContext(context);
    tex->SetInternalFormat(gl_internal_format(f));
    tex->SetFormat(GL_RED);
    tex->SetWrapS(vtkTextureObject::ClampToEdge);
    tex->SetWrapT(vtkTextureObject::ClampToEdge);
    tex->SetWrapR(vtkTextureObject::ClampToEdge);
    tex->SetMinificationFilter(vtkTextureObject::Linear);
    tex->SetMagnificationFilter(vtkTextureObject::Linear);
    const void* data = grid.data->data();
    std::vector<float> widened;  // 32-bit integers and doubles: no 32-bit normalised format
    int vtk_type = VTK_FLOAT;
    switch (grid.type) {
        case ScalarType::UInt8:
            vtk_type = VTK_UNSIGNED_CHAR;
            break;
        case ScalarType::Int8:
            vtk_type = VTK_SIGNED_CHAR;
            break;
        case ScalarType::UInt16:
            vtk_type = VTK_UNSIGNED_SHORT;
            break;
        case ScalarType::Int16:
            vtk_type = VTK_SHORT;
            break;
        case ScalarType::Float32:
            vtk_type = VTK_FLOAT;
            break;
        case ScalarType::UInt32:
        case ScalarType::Int32:
        case ScalarType::Float64:
            widened.resize(grid.voxel_count());
            for (size_t i = 0; i < widened.size(); ++i)
                widened[i] = static_cast<float>(grid.stored(i));
            data = widened.data();
            vtk_type = VTK_FLOAT;
            break;
    }
    // NaN voxels (float data): only then does the program interpolate by hand (GridPlan::nan).
    g.nan = false;
    if (grid.type == ScalarType::Float32 || grid.type == ScalarType::Float64) {
        size_t nans = 0;
        double lo, hi;
        grid.value_range(&lo, &hi, &nans);
        g.nan = nans > 0;
    }
    tex->SetDataType(tex->GetDefaultDataType(vtk_type));
    if (!tex->Create3DFromRaw(grid.dims[0], grid.dims[1], grid.dims[2], 1, vtk_type,
                              const_cast<void*>(data)))
        fail("GL backend: could not create the 3D texture of a grid");
    g.tex = tex;
    ++counters.grid_uploads;
}

void GlRenderer::Impl::update_masks(const std::vector<const RenderVolume*>& vols) {
    decltype(atlas_masks) want;
    for (const RenderVolume* v : vols)
        if (v->mask) want.push_back({v->mask, v->crop.size()});
    if (want == atlas_masks && pages.size() == atlas.pages.size() && atlas_bits == mask_bits)
        return;
    for (auto& p : pages) p->ReleaseGraphicsResources(context);
    pages.clear();
    atlas_masks.clear();
    atlas = AtlasLayout{};
    if (want.empty()) return;
    std::vector<std::array<int, 3>> sizes;
    for (const auto& m : want) sizes.push_back(m.second);
    atlas = pack_atlas(sizes, vtkTextureObject::GetMaximumTextureSize3D(context));
    vtkOpenGLState* gs = context->GetState();
    for (const auto& ps : atlas.pages) {
        auto tex = vtkSmartPointer<vtkTextureObject>::New();
        tex->SetContext(context);
        // R8 by default (masks are most of the GPU memory of a segmented scene); llvmpipe
        // returns filtered 8-bit texels rounded to 1/255, so set_mask_bits(16) trades twice
        // the memory for CPU-exact mask fractions (docs/gl_backend.md).
        tex->SetInternalFormat(mask_bits == 16 ? GL_R16 : GL_R8);
        tex->SetFormat(GL_RED);
        tex->SetDataType(GL_UNSIGNED_BYTE);
        tex->SetWrapS(vtkTextureObject::ClampToEdge);
        tex->SetWrapT(vtkTextureObject::ClampToEdge);
        tex->SetWrapR(vtkTextureObject::ClampToEdge);
        tex->SetMinificationFilter(vtkTextureObject::Linear);
        tex->SetMagnificationFilter(vtkTextureObject::Linear);
        // Zeros, so that texels between masks are defined (the shader never reads them).
        std::vector<uint8_t> zeros(static_cast<size_t>(ps[0]) * ps[1] * ps[2], 0);
        if (!tex->Create3DFromRaw(ps[0], ps[1], ps[2], 1, VTK_UNSIGNED_CHAR, zeros.data()))
            fail("GL backend: could not create a mask atlas page");
        pages.push_back(tex);
    }
    for (size_t i = 0; i < want.size(); ++i) {
        const AtlasPlacement& pl = atlas.placements[i];
        const auto& s = want[i].second;
        if (want[i].first->size() != static_cast<size_t>(s[0]) * s[1] * s[2])
            fail("GL backend: a mask does not match its crop box");
        vtkTextureObject* tex = pages[pl.page];
        tex->Activate();
        gs->vtkglPixelStorei(GL_UNPACK_ALIGNMENT, 1);
        glTexSubImage3D(GL_TEXTURE_3D, 0, pl.offset[0], pl.offset[1], pl.offset[2], s[0], s[1],
                        s[2], GL_RED, GL_UNSIGNED_BYTE, want[i].first->data());
        tex->Deactivate();
    }
    atlas_masks = std::move(want);
    atlas_bits = mask_bits;
    ++counters.mask_uploads;
}

void GlRenderer::Impl::update_tables(const std::vector<const RenderVolume*>& vols,
                                     const RenderSettings& st) {
    std::vector<uint64_t> keys;
    for (const RenderVolume* v : vols) keys.push_back(table_key(*v, st));
    if (keys == table_keys && table_tex) return;
    tables.clear();
    int longest = 1;
    for (const RenderVolume* v : vols) {
        tables.push_back(build_table(v->tf, *v->grid, st.sample_distance, st.lut_size));
        longest = std::max(longest, tables.back().n);
    }
    // One row per table when it fits the texture width, else the table wraps over rows.
    const int max2d = vtkTextureObject::GetMaximumTextureSize(context);
    table_width = std::min(longest, max2d);
    int rows = 0;
    table_rows.clear();
    for (const Table& t : tables) {
        int r = (t.n + table_width - 1) / table_width;
        std::array<int, Table::kRows> at;
        for (int k = 0; k < Table::kRows; ++k) at[k] = rows + k * r;
        table_rows.push_back(at);
        rows += Table::kRows * r;
    }
    if (rows > max2d) fail("GL backend: transfer-function tables exceed the texture size");
    std::vector<float> texels(static_cast<size_t>(table_width) * rows * 4, 0.0f);
    for (size_t i = 0; i < tables.size(); ++i) {
        const auto parts = tables[i].rows();
        for (int k = 0; k < Table::kRows; ++k)
            std::copy(parts[k]->begin(), parts[k]->end(),
                      texels.begin() + static_cast<size_t>(table_rows[i][k]) * table_width * 4);
    }
    if (!table_tex) {
        table_tex = vtkSmartPointer<vtkTextureObject>::New();
        table_tex->SetContext(context);
        table_tex->SetInternalFormat(GL_RGBA32F);
        table_tex->SetFormat(GL_RGBA);
        table_tex->SetDataType(GL_FLOAT);
        table_tex->SetMinificationFilter(vtkTextureObject::Nearest);
        table_tex->SetMagnificationFilter(vtkTextureObject::Nearest);
        table_tex->SetWrapS(vtkTextureObject::ClampToEdge);
        table_tex->SetWrapT(vtkTextureObject::ClampToEdge);
    }
    if (!table_tex->Create2DFromRaw(table_width, rows, 4, VTK_FLOAT, texels.data()))
        fail("GL backend: could not write the transfer-function tables");
    table_keys = std::move(keys);
    ++counters.table_uploads;
}

void GlRenderer::Impl::update_preintegration(const std::vector<const RenderVolume*>& vols,
                                             const RenderSettings& st) {
    std::vector<uint64_t> keys;
    bool any = false;
    for (const RenderVolume* v : vols) {
        bool pre = is_preintegrated(*v, st);
        keys.push_back(pre ? preintegration_key(*v, st) | 1 : 0);
        any |= pre;
    }
    if (keys == pre_keys && (pre_tex || !any)) return;
    // Distinct tables; the ones already built are kept (a TF edit rebuilds only its table).
    std::vector<PreTable> old = std::move(pre_tables);
    pre_tables.clear();
    pre_index.assign(vols.size(), -1);
    for (size_t i = 0; i < vols.size(); ++i) {
        if (!keys[i]) continue;
        int found = -1;
        for (size_t t = 0; t < pre_tables.size(); ++t)
            if (pre_tables[t].key == keys[i]) found = static_cast<int>(t);
        if (found < 0) {
            PreTable pt;
            pt.key = keys[i];
            for (const PreTable& o : old)
                if (o.key == keys[i]) pt.table = o.table;
            if (!pt.table) {
                pt.table = std::make_shared<PreintegrationTable>(build_preintegration_table(
                    vols[i]->tf, st.sample_distance, st.preintegration_size));
                ++counters.preintegration_builds;
            }
            found = static_cast<int>(pre_tables.size());
            pre_tables.push_back(pt);
        }
        pre_index[i] = found;
    }
    pre_keys = std::move(keys);
    if (pre_tables.empty()) {
        if (pre_tex) pre_tex->ReleaseGraphicsResources(context);
        pre_tex = nullptr;
        return;
    }
    // Shelves: tables left to right, a new row of tables where the texture width ends.
    const int max2d = vtkTextureObject::GetMaximumTextureSize(context);
    int x = 0, y = 0, row = 0, width = 1;
    for (PreTable& pt : pre_tables) {
        const int n = pt.table->n;
        if (n > max2d) fail("GL backend: a pre-integration table is larger than the texture size");
        if (x + n > max2d) {
            y += row;
            x = row = 0;
        }
        pt.x0 = x;
        pt.y0 = y;
        x += n;
        row = std::max(row, n);
        width = std::max(width, x);
    }
    const int height = y + row;
    if (height > max2d)
        fail("GL backend: the pre-integration tables exceed the texture size (fewer distinct "
             "transfer functions or a smaller preintegration_size)");
    std::vector<float> texels(static_cast<size_t>(width) * height * 4, 0.0f);
    for (const PreTable& pt : pre_tables) {
        const int n = pt.table->n;
        for (int i = 0; i < n; ++i)
            std::copy(pt.table->e.begin() + static_cast<size_t>(i) * n * 4,
                      pt.table->e.begin() + static_cast<size_t>(i + 1) * n * 4,
                      texels.begin() + (static_cast<size_t>(pt.y0 + i) * width + pt.x0) * 4);
    }
    if (!pre_tex) {
        pre_tex = vtkSmartPointer<vtkTextureObject>::New();
        pre_tex->SetContext(context);
        pre_tex->SetInternalFormat(GL_RGBA32F);
        pre_tex->SetFormat(GL_RGBA);
        pre_tex->SetDataType(GL_FLOAT);
        pre_tex->SetMinificationFilter(vtkTextureObject::Linear);
        pre_tex->SetMagnificationFilter(vtkTextureObject::Linear);
        pre_tex->SetWrapS(vtkTextureObject::ClampToEdge);
        pre_tex->SetWrapT(vtkTextureObject::ClampToEdge);
    }
    if (!pre_tex->Create2DFromRaw(width, height, 4, VTK_FLOAT, texels.data()))
        fail("GL backend: could not write the pre-integration tables");
    pre_size[0] = width;
    pre_size[1] = height;
    ++counters.table_uploads;
}

// The program of plan p, from the cache or compiled (counted in *compiles); its source in
// *source_out when given.
GlRenderer::Impl::Program* GlRenderer::Impl::program_for(const ProgramPlan& p, std::string* source_out,
                                                         int* compiles) {
    std::string src = fragment_source(p);
    uint64_t key = source_hash(src);
    auto it = programs.find(key);
    if (it != programs.end() && it->second.source == src) {
        if (source_out) *source_out = std::move(src);
        return &it->second;
    }
    Program np;
    np.source = src;
    // The default vertex shader of the quad helper passes the full-viewport quad through.
    np.quad = std::make_unique<vtkOpenGLQuadHelper>(context, nullptr, np.source.c_str(), "");
    ++*compiles;
    if (!np.quad->Program || !np.quad->Program->GetCompiled()) {
        np.quad->ReleaseGraphicsResources(context);
        fail("GL backend: the generated GLSL program did not compile (VTK logged the error)");
    }
    Program& slot = programs[key];
    if (slot.quad) {  // hash collision: replace (and forget every pointer to the old one)
        slot.quad->ReleaseGraphicsResources(context);
        for (auto& kv : subsets)
            if (kv.second == &slot) kv.second = nullptr;
    }
    slot = std::move(np);
    if (source_out) *source_out = std::move(src);
    return &slot;
}

void GlRenderer::Impl::select_program() {
    const int before = counters.compiles;
    Program* p = program_for(plan, &source, &counters.compiles);
    if (counters.compiles == before && program != p) ++counters.cache_hits;
    program = p;
    subsets.clear();
}

GlRenderer::GlRenderer() : impl_(new Impl) {}

GlRenderer::~GlRenderer() {
    // GL objects need their context; VTK calls release() through the mapper's
    // ReleaseGraphicsResources before a window goes away. If that did not happen and the
    // window still exists, free them here.
    if (impl_->window) impl_->release_all(impl_->window);
}

bool GlRenderer::has_volumes() const { return impl_->have_plan && !impl_->params.empty(); }
const GlCounters& GlRenderer::counters() const { return impl_->counters; }
const ProgramPlan& GlRenderer::plan() const { return impl_->plan; }
const std::string& GlRenderer::source() const {
    static const std::string none;
    return impl_->have_plan ? impl_->source : none;
}

void GlRenderer::set_mask_bits(int bits) {
    if (bits != 8 && bits != 16) fail("GL backend: mask textures are 8 or 16 bit");
    impl_->mask_bits = bits;
}

int GlRenderer::mask_bits() const { return impl_->mask_bits; }

void GlRenderer::set_generic_volume_count(int n) { impl_->generic_count = std::max(1, n); }
int GlRenderer::generic_volume_count() const { return impl_->generic_count; }

void GlRenderer::invalidate() { impl_->release_data(impl_->window); }

void GlRenderer::release(vtkWindow* win) {
    impl_->release_all(win);
    impl_->window = nullptr;
}

bool supports_integrator(Integrator i) {
    return i == Integrator::Exponential || i == Integrator::Preintegrated;
}

void GlRenderer::prepare(vtkOpenGLRenderWindow* win, const std::vector<RenderVolume>& volumes,
                         const RenderSettings& st) {
    Impl& m = *impl_;
    if (!win) fail("GL backend: no OpenGL render window");
    if (!supports_integrator(st.integrator))
        fail(std::string("GL backend: no ") + integrator_name(st.integrator) + " integrator (CPU only)");
    st.validate("GL backend");
    m.bind_context(win);
    m.settings = st;

    std::vector<const RenderVolume*> vols;
    for (const auto& v : volumes) {
        if (!v.grid || !v.grid->data) fail("GL backend: volume \"" + v.name + "\" has no voxels");
        if (v.crop.empty()) continue;  // empty: no code, no texture
        vols.push_back(&v);
    }
    m.params.clear();
    m.have_plan = false;
    if (vols.empty()) return;

    // Every distinct grid, the mask pages, the tables and the depth take a texture unit each.
    // More grids than that (a vtkMultiVolume of many inputs: a grid each) are packed into few
    // (grid_pack.h); refuse before uploading anything when even those are too many.
    GLint units = 16;
    glGetIntegerv(GL_MAX_TEXTURE_IMAGE_UNITS, &units);
    auto check_units = [&](size_t grids, size_t pages) {
        if (static_cast<GLint>(grids + pages + 4) > units)
            fail("GL backend: the scene needs " + std::to_string(grids + pages + 4) +
                 " texture units, this GL has " + std::to_string(units) +
                 " (distinct CT grids each take one, after packing the small ones)");
    };
    auto count_grids = [](const std::vector<const RenderVolume*>& vs) {
        std::vector<const Grid*> distinct;
        for (const RenderVolume* v : vs)
            if (std::find(distinct.begin(), distinct.end(), v->grid.get()) == distinct.end())
                distinct.push_back(v->grid.get());
        return distinct.size();
    };
    {
        const int max3d = vtkTextureObject::GetMaximumTextureSize3D(win);
        std::vector<std::array<int, 3>> mask_sizes;
        for (const RenderVolume* v : vols)
            if (v->mask) mask_sizes.push_back(v->crop.size());
        const size_t pages = mask_sizes.empty() ? 0 : pack_atlas(mask_sizes, max3d).pages.size();
        if (static_cast<GLint>(count_grids(vols) + pages + 4) > units)
            vols = m.packer.pack(vols, max3d);
        else
            m.packer.clear();
        m.counters.packed_sources = m.packer.packed_sources();
        m.counters.packed_grids = m.packer.packed_grids();
        check_units(count_grids(vols), pages);
    }

    // Grids: one texture per distinct Grid, uploaded once; the rest of the cache is dropped.
    for (auto& kv : m.grids) kv.second.used = false;
    m.grid_order.clear();
    ProgramPlan plan;
    std::map<const Grid*, int> grid_index;
    for (const RenderVolume* v : vols) {
        const Grid* g = v->grid.get();
        if (grid_index.count(g)) continue;
        grid_index[g] = static_cast<int>(m.grid_order.size());
        m.grid_order.push_back(g);
        Impl::GridTex& gt = m.grids[g];
        if (!gt.tex) {
            gt.grid = v->grid;
            try {
                m.upload_grid(gt);
            } catch (...) {
                m.grids.erase(g);  // no half-made entry stays behind
                throw;
            }
        }
        gt.used = true;
        plan.grids.push_back({g->type, gt.nan});
    }
    for (auto it = m.grids.begin(); it != m.grids.end();) {
        if (it->second.used) {
            ++it;
            continue;
        }
        if (it->second.tex) it->second.tex->ReleaseGraphicsResources(win);
        it = m.grids.erase(it);
    }
    m.update_masks(vols);
    m.update_tables(vols, st);
    m.update_preintegration(vols, st);
    plan.mask_pages = static_cast<int>(m.pages.size());
    plan.table_wrap = false;
    for (const Table& t : m.tables) plan.table_wrap |= t.n > m.table_width;
    check_units(plan.grids.size(), m.pages.size());
    plan.subspace_length = st.subspace_length;
    plan.overlap = st.overlap;
    plan.generic = static_cast<int>(vols.size()) > m.generic_count;

    size_t mask_i = 0;
    m.scene_lo = {INFINITY, INFINITY, INFINITY};
    m.scene_hi = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t i = 0; i < vols.size(); ++i) {
        const RenderVolume& v = *vols[i];
        VolumePlan vp;
        vp.name = v.name;
        vp.grid = grid_index[v.grid.get()];
        vp.linear = v.interpolation == Interpolation::Linear;
        VolumeParams p;
        bool ok = true;
        Mat4 w2i = inverse(v.index_to_world(), &ok);
        if (!ok) fail("GL backend: volume \"" + v.name + "\" has a singular transform");
        p.world_to_index = w2i;
        for (int c = 0; c < 3; ++c)
            for (int r = 0; r < 3; ++r) p.index_mat[c * 3 + r] = static_cast<float>(w2i(r, c));
        Vec3 wlo, whi;
        v.world_bounds(&wlo, &whi);
        for (int a = 0; a < 3; ++a) {
            m.scene_lo[a] = std::min(m.scene_lo[a], wlo[a]);
            m.scene_hi[a] = std::max(m.scene_hi[a], whi[a]);
        }
        double lo[3], hi[3];
        v.index_bounds(lo, hi);
        p.corners = box_corners(v.index_to_world(), lo, hi);
        to_float3(lo, p.lo);
        to_float3(hi, p.hi);
        const Table& t = m.tables[i];
        p.lut[0] = t.scale;
        p.lut[1] = t.bias;
        p.lut[2] = static_cast<float>(t.n - 1);
        p.lut[3] = 0;
        p.rows[0] = m.table_rows[i][0];
        p.rows[1] = m.table_rows[i][1];
        p.rows[2] = m.table_rows[i][2];
        p.rows[3] = m.table_rows[i][3];
        p.rows[4] = m.table_rows[i][4];
        p.rows[5] = m.table_rows[i][5];
        if (t.stiff) {
            // Its TF reaches kStiffOpacity: the program gets the stiff branch for it (a TF edit
            // across that opacity switches program; below it the code is not there at all).
            // The key: what the classifier compares, the table read's e.a (alpha of ds with a
            // mask, tau of ds without) or a pre-integrated segment's depth (tau of ds).
            vp.stiff = p.stiff = true;
            p.stiff_key = v.mask && m.pre_index[i] < 0 ? t.alpha_stiff : t.tau_stiff;
            p.stiff_alpha = t.alpha_stiff, p.stiff_tau = t.tau_stiff;
            p.stiff_table[0] = t.k;
            p.stiff_table[1] = t.k0;
            p.stiff_table[2] = static_cast<float>(t.n);
            p.stiff_table[3] = static_cast<float>(v.tf.unit_distance);
        }
        p.unit = static_cast<float>(v.tf.unit_distance);
        p.grid = vp.grid;
        p.linear = vp.linear;
        if (m.pre_index[i] >= 0) {
            const Impl::PreTable& pt = m.pre_tables[m.pre_index[i]];
            const PreintegrationTable& t = *pt.table;
            vp.preintegrated = p.pre = true;
            p.pre_table[0] = static_cast<float>(pt.x0);
            p.pre_table[1] = static_cast<float>(pt.y0);
            p.pre_table[2] = static_cast<float>(t.n);
            p.pre_table[3] = 1;
            p.pre_range[0] = static_cast<float>(t.lo);
            p.pre_range[1] = static_cast<float>(t.hi);
            p.pre_range[2] = static_cast<float>(t.sigma_lo);
            p.pre_range[3] = static_cast<float>(t.sigma_hi);
            const double clo[3] = {t.color_lo.r, t.color_lo.g, t.color_lo.b};
            const double chi[3] = {t.color_hi.r, t.color_hi.g, t.color_hi.b};
            to_float3(clo, p.pre_lo);
            to_float3(chi, p.pre_hi);
            p.rescale[0] = static_cast<float>(v.grid->rescale_slope);
            p.rescale[1] = static_cast<float>(v.grid->rescale_intercept);
        }
        if (v.mask) {
            const AtlasPlacement& pl = m.atlas.placements[mask_i++];
            vp.mask_page = pl.page;
            p.page = pl.page;
            p.mask = true;
            auto cs = v.crop.size();
            for (int a = 0; a < 3; ++a) {
                p.mask_lo[a] = static_cast<float>(v.crop.lo[a]);
                p.mask_max[a] = static_cast<float>(cs[a] - 1);
                p.mask_offset[a] = static_cast<float>(pl.offset[a]);
            }
        }
        plan.volumes.push_back(vp);
        m.params.push_back(p);
    }
    // The same plan as last time: the same program, nothing to generate.
    if (!m.program || plan != m.plan) {
        m.plan = plan;
        m.program = nullptr;  // stays null if the new program fails
        m.select_program();
    } else {
        m.plan = plan;  // names may differ; they are not in the source
    }
    m.have_plan = true;
}

void GlRenderer::draw(const GlView& view) {
    Impl& m = *impl_;
    if (!has_volumes() || !m.program) return;
    if (view.size[0] < 1 || view.size[1] < 1) return;
    vtkOpenGLRenderWindow* win = m.context;

    // Camera frame as RayGenerator builds it (double precision, then float uniforms).
    const Camera& cam = view.camera;
    const ViewBasis vb = view_basis(cam, view.size[0], view.size[1]);
    const Vec3 fwd = vb.forward, right = vb.right, up = vb.up;
    const double half_h = vb.half_h, half_w = vb.half_w;
    auto v3 = [](Vec3 v) { return std::array<float, 3>{float(v.x), float(v.y), float(v.z)}; };
    // The reference sample (raycast_fs.glsl): k_ref = the last sample before the scene's
    // centre along the view, t_ref = k_ref ds in double. The shader counts t and k from it.
    const double ds = m.settings.sample_distance;
    Vec3 centre = (m.scene_lo + m.scene_hi) * 0.5;
    double along = dot(centre - cam.position, fwd);
    const double t_ref = along > 0 && std::isfinite(along) ? std::floor(along / ds) * ds : 0.0;
    const Vec3 ref = cam.position + fwd * t_ref;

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
        Impl::Program* program;
        std::vector<int> volumes;  // a subset pass's volumes; empty: the scene's program
        std::vector<ScreenRect> rects;
        GLint first = 0, count = 0;
    };
    std::vector<Pass> passes;
    std::vector<BoxCorners> boxes;
    for (const VolumeParams& p : m.params) boxes.push_back(p.corners);
    if (m.plan.multi()) {
        std::vector<FootprintGroup> groups = footprint_groups(cam, view.size[0], view.size[1], boxes);
        std::stable_sort(groups.begin(), groups.end(),
                         [](const FootprintGroup& a, const FootprintGroup& b) { return a.pixels() > b.pixels(); });
        Pass whole{m.program, {}, {}};
        const int compiled_before = m.counters.subset_compiles;
        for (FootprintGroup& g : groups) {
            const bool fewer = g.boxes.size() < m.plan.volumes.size() &&
                               static_cast<int>(g.boxes.size()) <= m.generic_count;
            Impl::Program* prog = nullptr;
            if (fewer) {
                auto it = m.subsets.find(g.boxes);
                if (it != m.subsets.end() && it->second) {
                    prog = it->second;
                } else if (static_cast<int>(m.subsets.size()) < kMaxSubsetPrograms &&
                           m.counters.subset_compiles - compiled_before < kSubsetCompilesPerDraw) {
                    ProgramPlan sub = m.plan;
                    sub.volumes.clear();
                    for (int i : g.boxes) sub.volumes.push_back(m.plan.volumes[static_cast<size_t>(i)]);
                    sub.generic = false;
                    prog = m.subsets[g.boxes] = m.program_for(sub, nullptr, &m.counters.subset_compiles);
                }
            }
            if (prog)
                passes.push_back({prog, std::move(g.boxes), std::move(g.rects)});
            else
                whole.rects.insert(whole.rects.end(), g.rects.begin(), g.rects.end());
        }
        passes.push_back(std::move(whole));
    } else {
        passes.push_back({m.program, {}, footprint(cam, view.size[0], view.size[1], boxes)});
    }
    // Two triangles per rectangle, every pass's in one vertex buffer.
    std::vector<float> verts;
    long long pixels = 0, subset_pixels = 0;
    for (Pass& ps : passes) {
        ps.first = static_cast<GLint>(verts.size() / 4);
        for (const ScreenRect& r : ps.rects) {
            pixels += r.pixels();
            if (!ps.volumes.empty()) subset_pixels += r.pixels();
            const float x0 = float(r.x0) / view.size[0], x1 = float(r.x1) / view.size[0];
            const float y0 = float(r.y0) / view.size[1], y1 = float(r.y1) / view.size[1];
            for (auto [x, y] : {std::pair{x0, y0}, {x1, y0}, {x1, y1}, {x0, y0}, {x1, y1}, {x0, y1}})
                verts.insert(verts.end(), {2 * x - 1, 2 * y - 1, x, y});
        }
        ps.count = static_cast<GLint>(verts.size() / 4) - ps.first;
    }
    m.counters.pixels_drawn = pixels;
    m.counters.pixels_subset = subset_pixels;
    m.counters.viewport_pixels = static_cast<long long>(view.size[0]) * view.size[1];

    // Textures: grids, mask pages, tables, depth; each on its own unit, for every pass.
    std::vector<vtkTextureObject*> active;
    std::vector<std::pair<std::string, int>> samplers;
    auto bind = [&](vtkTextureObject* t, const std::string& name) {
        t->Activate();
        active.push_back(t);
        samplers.emplace_back(name, t->GetTextureUnit());
    };
    for (size_t g = 0; g < m.grid_order.size(); ++g) bind(m.grids[m.grid_order[g]].tex, uname("mvrGrid", g));
    for (size_t p = 0; p < m.pages.size(); ++p) bind(m.pages[p], uname("mvrMaskPage", p));
    bind(m.table_tex, "mvrTables");
    if (m.plan.preintegration() && m.pre_tex) bind(m.pre_tex, "mvrPreTables");
    vtkTextureObject* depth = view.depth;
    if (!depth) {
        // Samplers of different types may not share a unit, so the depth sampler always gets
        // a texture of its own; mvrUseDepth = 0 keeps the shader from reading it.
        if (!m.no_depth) {
            m.no_depth = vtkSmartPointer<vtkTextureObject>::New();
            m.no_depth->SetContext(win);
            float one = 1.0f;
            m.no_depth->CreateDepthFromRaw(1, 1, vtkTextureObject::Float32, VTK_FLOAT, &one);
        }
        depth = m.no_depth;
    }
    bind(depth, "mvrDepth");
    const bool generic_pass = m.plan.is_generic() && passes.back().count > 0;
    if (generic_pass) {
        // A row of kVolumeTexels RGBA texels per volume (layout: shaders/generic.glsl). The
        // reference point moves with the camera, so the rows are written every frame (a few
        // kilobytes for 100 volumes).
        constexpr int kVolumeTexels = 17;
        const int n = static_cast<int>(m.params.size());
        std::vector<float> rows(static_cast<size_t>(n) * kVolumeTexels * 4, 0.0f);
        for (int i = 0; i < n; ++i) {
            const VolumeParams& p = m.params[i];
            float* r = &rows[static_cast<size_t>(i) * kVolumeTexels * 4];
            Vec3 o = p.world_to_index.point(ref);
            for (int c = 0; c < 3; ++c) {
                for (int k = 0; k < 3; ++k) r[c * 4 + k] = p.index_mat[c * 3 + k];
                r[c * 4 + 3] = static_cast<float>(o[c]);
            }
            for (int a = 0; a < 3; ++a) {
                r[12 + a] = p.lo[a];
                r[16 + a] = p.hi[a];
                r[20 + a] = p.lut[a];
                r[28 + a] = p.mask_lo[a];
                r[32 + a] = p.mask_max[a];
                r[36 + a] = p.mask_offset[a];
            }
            r[15] = p.unit;
            r[19] = static_cast<float>(p.grid);
            r[23] = p.linear ? 1.0f : 0.0f;
            r[24] = static_cast<float>(p.rows[0]);
            r[25] = static_cast<float>(p.rows[1]);
            r[26] = p.mask ? static_cast<float>(p.page) : -1.0f;
            r[27] = static_cast<float>(p.rows[2]);
            // Stiff samples (generic.glsl texels 14, 15): the key the program's table read
            // compares (alpha of ds where the scene has masks, else tau of ds).
            r[56] = m.plan.mask_pages > 0 && !p.pre ? p.stiff_alpha : p.stiff_tau;
            r[57] = p.stiff_table[0], r[58] = p.stiff_table[1], r[59] = p.stiff_table[2];
            r[60] = p.stiff_table[3];
            r[61] = static_cast<float>(p.rows[3]);
            r[62] = static_cast<float>(m.plan.mask_pages > 0 ? p.rows[0] : p.rows[2]);
            r[63] = static_cast<float>(p.rows[4]);
            r[64] = static_cast<float>(p.rows[5]);
            for (int a = 0; a < 4; ++a) {
                r[40 + a] = p.pre_table[a];
                r[44 + a] = p.pre_range[a];
            }
            for (int a = 0; a < 3; ++a) {
                r[48 + a] = p.pre_lo[a];
                r[52 + a] = p.pre_hi[a];
            }
            r[51] = p.rescale[0];
            r[55] = p.rescale[1];
        }
        if (!m.volume_tex) {
            m.volume_tex = vtkSmartPointer<vtkTextureObject>::New();
            m.volume_tex->SetContext(win);
            m.volume_tex->SetInternalFormat(GL_RGBA32F);
            m.volume_tex->SetFormat(GL_RGBA);
            m.volume_tex->SetDataType(GL_FLOAT);
            m.volume_tex->SetMinificationFilter(vtkTextureObject::Nearest);
            m.volume_tex->SetMagnificationFilter(vtkTextureObject::Nearest);
            m.volume_tex->SetWrapS(vtkTextureObject::ClampToEdge);
            m.volume_tex->SetWrapT(vtkTextureObject::ClampToEdge);
        }
        if (!m.volume_tex->Create2DFromRaw(kVolumeTexels, n, 4, VTK_FLOAT, rows.data()))
            fail("GL backend: could not write the volume parameters");
        bind(m.volume_tex, "mvrVolumes");
    }
    float ndc[16];
    col_major(Mat4::translate(cam.position * -1.0) * view.ndc_to_world, ndc);

    // A pass's uniforms: the camera, the samplers, and its volumes' parameters (a subset pass's
    // volume i is the program's volume u where subset[u] = i).
    auto set_uniforms = [&](vtkShaderProgram* prog, const std::vector<int>& subset) {
        prog->SetUniformf("mvrTRef", static_cast<float>(t_ref));
        prog->SetUniform3f("mvrCamForward", v3(fwd).data());
        prog->SetUniform3f("mvrCamRight", v3(right * half_w).data());
        prog->SetUniform3f("mvrCamUp", v3(up * half_h).data());
        prog->SetUniformi("mvrParallel", cam.parallel ? 1 : 0);
        const float vs[2] = {float(view.size[0]), float(view.size[1])};
        prog->SetUniform2f("mvrViewportSize", vs);
        prog->SetUniformf("mvrDs", static_cast<float>(m.settings.sample_distance));
        const double term = m.settings.termination;
        prog->SetUniformf("mvrTauStop", term >= 1.0 ? 1e30f : static_cast<float>(-std::log1p(-std::max(0.0, term))));
        for (const auto& [name, unit] : samplers) prog->SetUniformi(name.c_str(), unit);
        for (size_t g = 0; g < m.grid_order.size(); ++g) {
            const Grid& grid = *m.grids[m.grid_order[g]].grid;
            const float inv[3] = {1.0f / grid.dims[0], 1.0f / grid.dims[1], 1.0f / grid.dims[2]};
            const float size[3] = {float(grid.dims[0]), float(grid.dims[1]), float(grid.dims[2])};
            prog->SetUniform3f(uname("mvrGridInvSize", g).c_str(), inv);
            prog->SetUniform3f(uname("mvrGridSize", g).c_str(), size);
        }
        for (size_t p = 0; p < m.pages.size(); ++p) {
            const auto& s = m.atlas.pages[p];
            const float inv[3] = {1.0f / s[0], 1.0f / s[1], 1.0f / s[2]};
            prog->SetUniform3f(uname("mvrMaskPageInvSize", p).c_str(), inv);
        }
        if (m.plan.preintegration() && m.pre_tex) {
            const float inv[2] = {1.0f / m.pre_size[0], 1.0f / m.pre_size[1]};
            prog->SetUniform2f("mvrPreInvSize", inv);
        }
        prog->SetUniformi("mvrTableWidth", m.table_width);
        prog->SetUniformi("mvrUseDepth", view.depth ? 1 : 0);
        prog->SetUniformMatrix4x4("mvrNdcToCamera", ndc);
        if (subset.empty() && m.plan.is_generic()) return;  // the volumes' rows (mvrVolumes)
        const size_t n = subset.empty() ? m.params.size() : subset.size();
        for (size_t u = 0; u < n; ++u) {  // u: the volume's index in the program
            VolumeParams& p = m.params[subset.empty() ? u : static_cast<size_t>(subset[u])];
            prog->SetUniformMatrix3x3(uname("mvrIndexMat", u).c_str(), p.index_mat);
            prog->SetUniform3f(uname("mvrRayO", u).c_str(), v3(p.world_to_index.point(ref)).data());
            prog->SetUniform3f(uname("mvrBoxLo", u).c_str(), p.lo);
            prog->SetUniform3f(uname("mvrBoxHi", u).c_str(), p.hi);
            prog->SetUniform4f(uname("mvrLut", u).c_str(), p.lut);
            prog->SetUniform2i(uname("mvrLutRows", u).c_str(), p.rows);
            prog->SetUniformi(uname("mvrLutDepthRow", u).c_str(), p.rows[2]);
            prog->SetUniformf(uname("mvrUnit", u).c_str(), p.unit);
            if (p.stiff) {
                prog->SetUniformf(uname("mvrStiffKey", u).c_str(), p.stiff_key);
                prog->SetUniform4f(uname("mvrStiffTable", u).c_str(), p.stiff_table);
                const float rows[4] = {static_cast<float>(p.rows[3]),
                                       static_cast<float>(p.mask ? p.rows[0] : p.rows[2]),
                                       static_cast<float>(p.rows[4]), static_cast<float>(p.rows[5])};
                prog->SetUniform4f(uname("mvrStiffRows", u).c_str(), rows);
            }
            if (p.pre) {
                prog->SetUniform4f(uname("mvrPreTable", u).c_str(), p.pre_table);
                prog->SetUniform4f(uname("mvrPreRange", u).c_str(), p.pre_range);
                prog->SetUniform3f(uname("mvrPreColorLo", u).c_str(), p.pre_lo);
                prog->SetUniform3f(uname("mvrPreColorHi", u).c_str(), p.pre_hi);
                prog->SetUniform2f(uname("mvrRescale", u).c_str(), p.rescale);
            }
            if (p.mask) {
                prog->SetUniform3f(uname("mvrMaskLo", u).c_str(), p.mask_lo);
                prog->SetUniform3f(uname("mvrMaskMax", u).c_str(), p.mask_max);
                prog->SetUniform3f(uname("mvrMaskOffset", u).c_str(), p.mask_offset);
            }
        }
    };

    vtkOpenGLState* gs = win->GetState();
    vtkOpenGLState::ScopedglEnableDisable blend(gs, GL_BLEND);
    vtkOpenGLState::ScopedglEnableDisable depth_test(gs, GL_DEPTH_TEST);
    vtkOpenGLState::ScopedglBlendFuncSeparate func(gs);
    vtkOpenGLState::ScopedglDepthMask mask(gs);
    gs->vtkglEnable(GL_BLEND);
    gs->vtkglDisable(GL_DEPTH_TEST);
    gs->vtkglDepthMask(GL_FALSE);
    // Premultiplied colour over what is in the framebuffer: C + (1 - A) dst.
    gs->vtkglBlendFuncSeparate(GL_ONE, GL_ONE_MINUS_SRC_ALPHA, GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
    if (!verts.empty()) {
        if (!m.footprint_vbo) {
            m.footprint_vbo = vtkSmartPointer<vtkOpenGLBufferObject>::New();
            m.footprint_vbo->SetType(vtkOpenGLBufferObject::ArrayBuffer);
        }
        if (!m.footprint_vbo->Upload(verts, vtkOpenGLBufferObject::ArrayBuffer))
            fail("GL backend: could not upload the footprint's vertices");
        for (const Pass& ps : passes) {
            if (ps.count == 0) continue;
            Impl::Program& pr = *ps.program;
            vtkShaderProgram* prog = pr.quad->Program;
            win->GetShaderCache()->ReadyShaderProgram(prog);
            if (!prog->GetCompiled()) fail("GL backend: the program is not usable");
            set_uniforms(prog, ps.volumes);
            if (!pr.footprint_vao) {
                pr.footprint_vao = vtkSmartPointer<vtkOpenGLVertexArrayObject>::New();
                pr.footprint_vao->Bind();
                const int stride = 4 * sizeof(float);
                if (!pr.footprint_vao->AddAttributeArray(prog, m.footprint_vbo, "ndCoordIn", 0, stride,
                                                         VTK_FLOAT, 2, false) ||
                    !pr.footprint_vao->AddAttributeArray(prog, m.footprint_vbo, "texCoordIn",
                                                         2 * sizeof(float), stride, VTK_FLOAT, 2, false)) {
                    pr.footprint_vao->Release();
                    pr.footprint_vao = nullptr;
                    fail("GL backend: could not bind the footprint's vertices to the program");
                }
            } else {
                pr.footprint_vao->Bind();
            }
            glDrawArrays(GL_TRIANGLES, ps.first, ps.count);
            pr.footprint_vao->Release();
        }
    }
    for (auto it = active.rbegin(); it != active.rend(); ++it) (*it)->Deactivate();
    ++m.counters.draws;
}

Image GlRenderer::render_image(vtkOpenGLRenderWindow* win, const std::vector<RenderVolume>& volumes,
                               const Camera& camera, const RenderSettings& st, double* seconds) {
    if (!win) fail("GL backend: no OpenGL render window");
    win->MakeCurrent();
    prepare(win, volumes, st);
    Image img(st.width, st.height);
    if (seconds) *seconds = 0;
    if (!has_volumes()) return img;

    auto color = vtkSmartPointer<vtkTextureObject>::New();
    color->SetContext(win);
    color->SetInternalFormat(GL_RGBA32F);
    color->SetFormat(GL_RGBA);
    color->SetDataType(GL_FLOAT);
    if (!color->Allocate2D(st.width, st.height, 4, VTK_FLOAT))
        fail("GL backend: could not allocate a float render target");
    auto fbo = vtkSmartPointer<vtkOpenGLFramebufferObject>::New();
    fbo->SetContext(win);
    vtkOpenGLState* gs = win->GetState();
    gs->PushFramebufferBindings();
    std::vector<float> pixels(static_cast<size_t>(st.width) * st.height * 4);
    std::string error;
    {
        fbo->Bind();
        fbo->AddColorAttachment(0, color);
        fbo->ActivateDrawBuffers(1);
        fbo->ActivateReadBuffer(0);
        const char* desc = nullptr;
        if (!vtkOpenGLFramebufferObject::GetFrameBufferStatus(GL_FRAMEBUFFER, desc)) {
            error =
                std::string("GL backend: float render target is incomplete: ") + (desc ? desc : "");
        } else {
            vtkOpenGLState::ScopedglViewport vp(gs);
            vtkOpenGLState::ScopedglEnableDisable scissor(gs, GL_SCISSOR_TEST);
            vtkOpenGLState::ScopedglClearColor clear(gs);
            gs->vtkglDisable(GL_SCISSOR_TEST);
            gs->vtkglViewport(0, 0, st.width, st.height);
            gs->vtkglClearColor(0, 0, 0, 0);
            gs->vtkglClear(GL_COLOR_BUFFER_BIT);
            GlView view;
            view.camera = camera;
            view.size[0] = st.width;
            view.size[1] = st.height;
            while (glGetError() != GL_NO_ERROR) {
            }
            glFinish();
            auto t0 = std::chrono::steady_clock::now();
            try {
                draw(view);
                glFinish();
            } catch (const std::exception& e) {
                error = e.what();
            }
            if (seconds)
                *seconds =
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            gs->vtkglPixelStorei(GL_PACK_ALIGNMENT, 4);
            glReadPixels(0, 0, st.width, st.height, GL_RGBA, GL_FLOAT, pixels.data());
            GLenum e = glGetError();
            if (error.empty() && e != GL_NO_ERROR)
                error = "GL backend: OpenGL error " + std::to_string(e) + " while drawing";
        }
        fbo->RemoveColorAttachment(0);
    }
    gs->PopFramebufferBindings();
    fbo->ReleaseGraphicsResources(win);
    color->ReleaseGraphicsResources(win);
    if (!error.empty()) fail(error);
    for (int y = 0; y < st.height; ++y)  // GL rows go up, mvr images down
        std::memcpy(img.pixel(0, st.height - 1 - y), &pixels[static_cast<size_t>(y) * st.width * 4],
                    sizeof(float) * 4 * st.width);
    return img;
}

}  // namespace mvr::gl
