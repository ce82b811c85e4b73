// GlRenderer (gl_renderer.h): its state, prepare() (what the volumes need resident, and the
// program of their plan) and render_image(). The GPU resources are in gl_resources.cpp, the
// draw in gl_draw.cpp.
#include "plugin/vtk/gl/gl_renderer.h"

#include <vtkOpenGLFramebufferObject.h>
#include <vtkOpenGLState.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "plugin/base/error.h"
#include "plugin/vtk/gl/gl_renderer_impl.h"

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

namespace {

void check_units(GLint units, size_t grids, size_t pages) {
    if (static_cast<GLint>(grids + pages + 4) > units)
        fail("GL backend: the scene needs " + std::to_string(grids + pages + 4) +
             " texture units, this GL has " + std::to_string(units) +
             " (distinct CT grids each take one, after packing the small ones)");
}

size_t count_grids(const std::vector<const RenderVolume*>& vs) {
    std::vector<const Grid*> distinct;
    for (const RenderVolume* v : vs)
        if (std::find(distinct.begin(), distinct.end(), v->grid.get()) == distinct.end())
            distinct.push_back(v->grid.get());
    return distinct.size();
}

}  // namespace

// Every distinct grid, the mask pages, the tables and the depth take a texture unit each.
// More grids than that (a vtkMultiVolume of many inputs: a grid each) are packed into few
// (grid_pack.h); refuse before uploading anything when even those are too many.
std::vector<const RenderVolume*> GlRenderer::Impl::fit_texture_units(std::vector<const RenderVolume*> vols,
                                                                     GLint units) {
    const int max3d = vtkTextureObject::GetMaximumTextureSize3D(context);
    std::vector<std::array<int, 3>> mask_sizes;
    for (const RenderVolume* v : vols)
        if (v->mask) mask_sizes.push_back(v->crop.size());
    const size_t npages = mask_sizes.empty() ? 0 : pack_atlas(mask_sizes, max3d).pages.size();
    if (static_cast<GLint>(count_grids(vols) + npages + 4) > units)
        vols = packer.pack(vols, max3d);
    else
        packer.clear();
    counters.packed_sources = packer.packed_sources();
    counters.packed_grids = packer.packed_grids();
    check_units(units, count_grids(vols), npages);
    return vols;
}

// Grids: one texture per distinct Grid, uploaded once; the rest of the cache is dropped.
void GlRenderer::Impl::upload_grids(const std::vector<const RenderVolume*>& vols, ProgramPlan& plan,
                                    std::map<const Grid*, int>& grid_index) {
    for (auto& kv : grids) kv.second.used = false;
    grid_order.clear();
    for (const RenderVolume* v : vols) {
        const Grid* g = v->grid.get();
        if (grid_index.count(g)) continue;
        grid_index[g] = static_cast<int>(grid_order.size());
        grid_order.push_back(g);
        GridTex& gt = grids[g];
        if (!gt.tex) {
            gt.grid = v->grid;
            try {
                upload_grid(gt);
            } catch (...) {
                grids.erase(g);  // no half-made entry stays behind
                throw;
            }
        }
        gt.used = true;
        plan.grids.push_back({g->type, gt.nan});
    }
    for (auto it = grids.begin(); it != grids.end();) {
        if (it->second.used) {
            ++it;
            continue;
        }
        if (it->second.tex) it->second.tex->ReleaseGraphicsResources(context);
        it = grids.erase(it);
    }
}

// Volume i's uniform values (and its part vp of the plan); mask_i: the next mask's placement.
VolumeParams GlRenderer::Impl::volume_params(const RenderVolume& v, size_t i, VolumePlan& vp, size_t& mask_i) {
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
        scene_lo[a] = std::min(scene_lo[a], wlo[a]);
        scene_hi[a] = std::max(scene_hi[a], whi[a]);
    }
    double lo[3], hi[3];
    v.index_bounds(lo, hi);
    p.corners = box_corners(v.index_to_world(), lo, hi);
    to_float3(lo, p.lo);
    to_float3(hi, p.hi);
    const Table& t = tables[i];
    p.lut[0] = t.scale;
    p.lut[1] = t.bias;
    p.lut[2] = static_cast<float>(t.n - 1);
    p.lut[3] = 0;
    p.rows[0] = table_rows[i][0];
    p.rows[1] = table_rows[i][1];
    p.rows[2] = table_rows[i][2];
    p.rows[3] = table_rows[i][3];
    p.rows[4] = table_rows[i][4];
    p.rows[5] = table_rows[i][5];
    if (t.stiff) {
        // Its TF reaches kStiffOpacity: the program gets the stiff branch for it (a TF edit
        // across that opacity switches program; below it the code is not there at all).
        // The key: what the classifier compares, the table read's e.a (alpha of ds with a
        // mask, tau of ds without) or a pre-integrated segment's depth (tau of ds).
        vp.stiff = p.stiff = true;
        p.stiff_key = v.mask && pre_index[i] < 0 ? t.alpha_stiff : t.tau_stiff;
        p.stiff_alpha = t.alpha_stiff, p.stiff_tau = t.tau_stiff;
        p.stiff_table[0] = t.k;
        p.stiff_table[1] = t.k0;
        p.stiff_table[2] = static_cast<float>(t.n);
        p.stiff_table[3] = static_cast<float>(v.tf.unit_distance);
    }
    p.unit = static_cast<float>(v.tf.unit_distance);
    p.grid = vp.grid;
    p.linear = vp.linear;
    if (pre_index[i] >= 0) {
        const PreTable& pt = pre_tables[pre_index[i]];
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
        const AtlasPlacement& pl = atlas.placements[mask_i++];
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
    return p;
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

    GLint units = 16;
    glGetIntegerv(GL_MAX_TEXTURE_IMAGE_UNITS, &units);
    vols = m.fit_texture_units(std::move(vols), units);
    ProgramPlan plan;
    std::map<const Grid*, int> grid_index;
    m.upload_grids(vols, plan, grid_index);
    m.update_masks(vols);
    m.update_tables(vols, st);
    m.update_preintegration(vols, st);
    plan.mask_pages = static_cast<int>(m.pages.size());
    plan.table_wrap = false;
    for (const Table& t : m.tables) plan.table_wrap |= t.n > m.table_width;
    check_units(units, plan.grids.size(), m.pages.size());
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
        VolumeParams p = m.volume_params(v, i, vp, mask_i);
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
