// What the GL backend keeps on the GPU (gl_renderer_impl.h): grid textures, the mask atlas,
// the transfer-function and pre-integration tables, and the programs by source hash.
#include <vtkOpenGLState.h>

#include <algorithm>

#include "plugin/base/error.h"
#include "plugin/vtk/gl/gl_renderer_impl.h"

namespace mvr::gl {

namespace detail {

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

// Everything a table depends on: a TF edit changes this key, and only the tables are redone.
uint64_t table_key(const RenderVolume& v, const RenderSettings& st) {
    Hasher h;  // the core's key of the sampled table (tf_table.h), hashed
    const std::string key = tf_table_key(v.tf.cache_key(), v.grid->rescale_slope, v.grid->rescale_intercept,
                                         st.sample_distance, st.lut_size);
    h.bytes(key.data(), key.size());
    return h.h;
}

// What a pre-integration table depends on: the TF (not the grid's rescale: the table is over
// rescaled scalars), the step and the entries per axis.
uint64_t preintegration_key(const RenderVolume& v, const RenderSettings& st) {
    Hasher h;  // the key the CPU caches the same table by (preintegration.h), hashed
    const std::string key = preintegration_table_key(v.tf.cache_key(), st.sample_distance, st.preintegration_size);
    h.bytes(key.data(), key.size());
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

vtkSmartPointer<vtkTextureObject> float_texture_2d(vtkOpenGLRenderWindow* context, int filter) {
    auto t = vtkSmartPointer<vtkTextureObject>::New();
    t->SetContext(context);
    t->SetInternalFormat(GL_RGBA32F);
    t->SetFormat(GL_RGBA);
    t->SetDataType(GL_FLOAT);
    t->SetMinificationFilter(filter);
    t->SetMagnificationFilter(filter);
    t->SetWrapS(vtkTextureObject::ClampToEdge);
    t->SetWrapT(vtkTextureObject::ClampToEdge);
    return t;
}

}  // namespace detail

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
    if (!table_tex) table_tex = float_texture_2d(context, vtkTextureObject::Nearest);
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
    if (!pre_tex) pre_tex = float_texture_2d(context, vtkTextureObject::Linear);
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

}  // namespace mvr::gl
