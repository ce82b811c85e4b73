// GlRenderer::draw (gl_renderer.h): the passes over the tiles the volumes project to, their
// vertices, the textures and uniforms, and the draw calls.
#include <vtkOpenGLShaderCache.h>
#include <vtkOpenGLState.h>

#include <algorithm>
#include <cmath>

#include "plugin/base/error.h"
#include "plugin/vtk/gl/gl_renderer_impl.h"

namespace mvr::gl {

namespace {

std::array<float, 3> v3(Vec3 v) { return std::array<float, 3>{float(v.x), float(v.y), float(v.z)}; }

}  // namespace

GlRenderer::Impl::ViewFrame GlRenderer::Impl::view_frame(const GlView& view) const {
    const Camera& cam = view.camera;
    const ViewBasis vb = view_basis(cam, view.size[0], view.size[1]);
    ViewFrame f;
    f.fwd = vb.forward, f.right = vb.right, f.up = vb.up;
    f.half_h = vb.half_h, f.half_w = vb.half_w;
    const double ds = settings.sample_distance;
    Vec3 centre = (scene_lo + scene_hi) * 0.5;
    double along = dot(centre - cam.position, f.fwd);
    f.t_ref = along > 0 && std::isfinite(along) ? std::floor(along / ds) * ds : 0.0;
    f.ref = cam.position + f.fwd * f.t_ref;
    return f;
}

// What each program draws (Pass, gl_renderer_impl.h).
std::vector<GlRenderer::Impl::Pass> GlRenderer::Impl::plan_passes(const GlView& view) {
    const Camera& cam = view.camera;
    std::vector<Pass> passes;
    std::vector<BoxCorners> boxes;
    for (const VolumeParams& p : params) boxes.push_back(p.corners);
    if (plan.multi()) {
        std::vector<FootprintGroup> groups = footprint_groups(cam, view.size[0], view.size[1], boxes);
        std::stable_sort(groups.begin(), groups.end(),
                         [](const FootprintGroup& a, const FootprintGroup& b) { return a.pixels() > b.pixels(); });
        Pass whole{program, {}, {}};
        const int compiled_before = counters.subset_compiles;
        for (FootprintGroup& g : groups) {
            const bool fewer = g.boxes.size() < plan.volumes.size() &&
                               static_cast<int>(g.boxes.size()) <= generic_count;
            Program* prog = nullptr;
            if (fewer) {
                auto it = subsets.find(g.boxes);
                if (it != subsets.end() && it->second) {
                    prog = it->second;
                } else if (static_cast<int>(subsets.size()) < kMaxSubsetPrograms &&
                           counters.subset_compiles - compiled_before < kSubsetCompilesPerDraw) {
                    ProgramPlan sub = plan;
                    sub.volumes.clear();
                    for (int i : g.boxes) sub.volumes.push_back(plan.volumes[static_cast<size_t>(i)]);
                    sub.generic = false;
                    prog = subsets[g.boxes] = program_for(sub, nullptr, &counters.subset_compiles);
                }
            }
            if (prog)
                passes.push_back({prog, std::move(g.boxes), std::move(g.rects)});
            else
                whole.rects.insert(whole.rects.end(), g.rects.begin(), g.rects.end());
        }
        passes.push_back(std::move(whole));
    } else {
        passes.push_back({program, {}, footprint(cam, view.size[0], view.size[1], boxes)});
    }
    return passes;
}

// Two triangles per rectangle, every pass's in one vertex buffer; each pass's range of it.
std::vector<float> GlRenderer::Impl::pass_vertices(std::vector<Pass>& passes, const GlView& view) {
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
    counters.pixels_drawn = pixels;
    counters.pixels_subset = subset_pixels;
    counters.viewport_pixels = static_cast<long long>(view.size[0]) * view.size[1];
    return verts;
}

// Grids, mask pages, tables and depth, each on its own unit, for every pass.
void GlRenderer::Impl::bind_textures(const GlView& view, Bindings& b) {
    for (size_t g = 0; g < grid_order.size(); ++g) b.bind(grids[grid_order[g]].tex, uname("mvrGrid", g));
    for (size_t p = 0; p < pages.size(); ++p) b.bind(pages[p], uname("mvrMaskPage", p));
    b.bind(table_tex, "mvrTables");
    if (plan.preintegration() && pre_tex) b.bind(pre_tex, "mvrPreTables");
    vtkTextureObject* depth = view.depth;
    if (!depth) {
        // Samplers of different types may not share a unit, so the depth sampler always gets
        // a texture of its own; mvrUseDepth = 0 keeps the shader from reading it.
        if (!no_depth) {
            no_depth = vtkSmartPointer<vtkTextureObject>::New();
            no_depth->SetContext(context);
            float one = 1.0f;
            no_depth->CreateDepthFromRaw(1, 1, vtkTextureObject::Float32, VTK_FLOAT, &one);
        }
        depth = no_depth;
    }
    b.bind(depth, "mvrDepth");
}

// The generic program's volume parameters: a row of texels per volume (mvrVolumes).
void GlRenderer::Impl::write_volume_rows(const Vec3& ref, Bindings& b) {
    // A row of kVolumeTexels RGBA texels per volume (layout: shaders/generic.glsl). The
    // reference point moves with the camera, so the rows are written every frame (a few
    // kilobytes for 100 volumes).
    constexpr int kVolumeTexels = 17;
    const int n = static_cast<int>(params.size());
    std::vector<float> rows(static_cast<size_t>(n) * kVolumeTexels * 4, 0.0f);
    for (int i = 0; i < n; ++i) {
        const VolumeParams& p = params[i];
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
        r[56] = plan.mask_pages > 0 && !p.pre ? p.stiff_alpha : p.stiff_tau;
        r[57] = p.stiff_table[0], r[58] = p.stiff_table[1], r[59] = p.stiff_table[2];
        r[60] = p.stiff_table[3];
        r[61] = static_cast<float>(p.rows[3]);
        r[62] = static_cast<float>(plan.mask_pages > 0 ? p.rows[0] : p.rows[2]);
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
    if (!volume_tex) volume_tex = float_texture_2d(context, vtkTextureObject::Nearest);
    if (!volume_tex->Create2DFromRaw(kVolumeTexels, n, 4, VTK_FLOAT, rows.data()))
        fail("GL backend: could not write the volume parameters");
    b.bind(volume_tex, "mvrVolumes");
}

// A pass's uniforms: the camera, the samplers, and its volumes' parameters (a subset pass's
// volume i is the program's volume u where subset[u] = i).
void GlRenderer::Impl::set_uniforms(vtkShaderProgram* prog, const std::vector<int>& subset, const ViewFrame& f,
                                    const GlView& view, const Bindings& b, float ndc[16]) {
    prog->SetUniformf("mvrTRef", static_cast<float>(f.t_ref));
    prog->SetUniform3f("mvrCamForward", v3(f.fwd).data());
    prog->SetUniform3f("mvrCamRight", v3(f.right * f.half_w).data());
    prog->SetUniform3f("mvrCamUp", v3(f.up * f.half_h).data());
    prog->SetUniformi("mvrParallel", view.camera.parallel ? 1 : 0);
    const float vs[2] = {float(view.size[0]), float(view.size[1])};
    prog->SetUniform2f("mvrViewportSize", vs);
    prog->SetUniformf("mvrDs", static_cast<float>(settings.sample_distance));
    const double term = settings.termination;
    prog->SetUniformf("mvrTauStop", term >= 1.0 ? 1e30f : static_cast<float>(-std::log1p(-std::max(0.0, term))));
    for (const auto& [name, unit] : b.samplers) prog->SetUniformi(name.c_str(), unit);
    for (size_t g = 0; g < grid_order.size(); ++g) {
        const Grid& grid = *grids[grid_order[g]].grid;
        const float inv[3] = {1.0f / grid.dims[0], 1.0f / grid.dims[1], 1.0f / grid.dims[2]};
        const float size[3] = {float(grid.dims[0]), float(grid.dims[1]), float(grid.dims[2])};
        prog->SetUniform3f(uname("mvrGridInvSize", g).c_str(), inv);
        prog->SetUniform3f(uname("mvrGridSize", g).c_str(), size);
    }
    for (size_t p = 0; p < pages.size(); ++p) {
        const auto& s = atlas.pages[p];
        const float inv[3] = {1.0f / s[0], 1.0f / s[1], 1.0f / s[2]};
        prog->SetUniform3f(uname("mvrMaskPageInvSize", p).c_str(), inv);
    }
    if (plan.preintegration() && pre_tex) {
        const float inv[2] = {1.0f / pre_size[0], 1.0f / pre_size[1]};
        prog->SetUniform2f("mvrPreInvSize", inv);
    }
    prog->SetUniformi("mvrTableWidth", table_width);
    prog->SetUniformi("mvrUseDepth", view.depth ? 1 : 0);
    prog->SetUniformMatrix4x4("mvrNdcToCamera", ndc);
    if (subset.empty() && plan.is_generic()) return;  // the volumes' rows (mvrVolumes)
    const size_t n = subset.empty() ? params.size() : subset.size();
    for (size_t u = 0; u < n; ++u) {  // u: the volume's index in the program
        VolumeParams& p = params[subset.empty() ? u : static_cast<size_t>(subset[u])];
        prog->SetUniformMatrix3x3(uname("mvrIndexMat", u).c_str(), p.index_mat);
        prog->SetUniform3f(uname("mvrRayO", u).c_str(), v3(p.world_to_index.point(f.ref)).data());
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
}

// The passes' draw calls, blended over the framebuffer.
void GlRenderer::Impl::draw_passes(const std::vector<Pass>& passes, const std::vector<float>& verts,
                                   const ViewFrame& f, const GlView& view, const Bindings& b,
                                   float ndc[16]) {
    const PremultipliedOver over(context);
    if (!verts.empty()) {
        if (!footprint_vbo) {
            footprint_vbo = vtkSmartPointer<vtkOpenGLBufferObject>::New();
            footprint_vbo->SetType(vtkOpenGLBufferObject::ArrayBuffer);
        }
        if (!footprint_vbo->Upload(verts, vtkOpenGLBufferObject::ArrayBuffer))
            fail("GL backend: could not upload the footprint's vertices");
        for (const Pass& ps : passes) {
            if (ps.count == 0) continue;
            Program& pr = *ps.program;
            vtkShaderProgram* prog = pr.quad->Program;
            context->GetShaderCache()->ReadyShaderProgram(prog);
            if (!prog->GetCompiled()) fail("GL backend: the program is not usable");
            set_uniforms(prog, ps.volumes, f, view, b, ndc);
            if (!pr.footprint_vao) {
                pr.footprint_vao = vtkSmartPointer<vtkOpenGLVertexArrayObject>::New();
                pr.footprint_vao->Bind();
                const int stride = 4 * sizeof(float);
                if (!pr.footprint_vao->AddAttributeArray(prog, footprint_vbo, "ndCoordIn", 0, stride,
                                                         VTK_FLOAT, 2, false) ||
                    !pr.footprint_vao->AddAttributeArray(prog, footprint_vbo, "texCoordIn",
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
}

PremultipliedOver::PremultipliedOver(vtkOpenGLRenderWindow* win)
    : blend_(win->GetState(), GL_BLEND),
      depth_test_(win->GetState(), GL_DEPTH_TEST),
      func_(win->GetState()),
      mask_(win->GetState()) {
    vtkOpenGLState* gs = win->GetState();
    gs->vtkglEnable(GL_BLEND);
    gs->vtkglDisable(GL_DEPTH_TEST);
    gs->vtkglDepthMask(GL_FALSE);
    gs->vtkglBlendFuncSeparate(GL_ONE, GL_ONE_MINUS_SRC_ALPHA, GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
}

void GlRenderer::draw(const GlView& view) {
    Impl& m = *impl_;
    if (!has_volumes() || !m.program) return;
    if (view.size[0] < 1 || view.size[1] < 1) return;
    const Impl::ViewFrame f = m.view_frame(view);
    std::vector<Impl::Pass> passes = m.plan_passes(view);
    const std::vector<float> verts = m.pass_vertices(passes, view);
    Impl::Bindings b;
    m.bind_textures(view, b);
    if (m.plan.is_generic() && passes.back().count > 0) m.write_volume_rows(f.ref, b);
    float ndc[16];
    col_major(Mat4::translate(view.camera.position * -1.0) * view.ndc_to_world, ndc);
    m.draw_passes(passes, verts, f, view, b, ndc);
    for (auto it = b.active.rbegin(); it != b.active.rend(); ++it) (*it)->Deactivate();
    ++m.counters.draws;
}

}  // namespace mvr::gl
