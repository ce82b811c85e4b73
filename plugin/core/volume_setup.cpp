// The frame's set-up of each volume and of the camera (volume_setup_internal.h).
#include "plugin/core/volume_setup_internal.h"

#include "plugin/base/error.h"
#include "plugin/core/tables_internal.h"

namespace mvr::detail {

using kernel::VolumeSetup;

Frame camera_frame(const Camera& cam, int w, int h) {
    Frame f;
    RayGenerator g(cam, w, h);
    // Recover the frame from rays through known points (keeps one definition of the camera).
    Ray c = g.ray(w * 0.5, h * 0.5), r = g.ray(w, h * 0.5), u = g.ray(w * 0.5, 0);
    f.parallel = cam.parallel;
    f.fwd = g.forward();
    if (cam.parallel) {
        f.pos = c.origin;
        f.right = r.origin - c.origin;  // already scaled by half_w
        f.up = u.origin - c.origin;
        f.half_w = f.half_h = 1;
    } else {
        f.pos = cam.position;
        // r.dir = normalize(fwd + right * half_w): right * half_w = r.dir / dot(r.dir, fwd) - fwd.
        f.right = r.dir / dot(r.dir, f.fwd) - f.fwd;
        f.up = u.dir / dot(u.dir, f.fwd) - f.fwd;
        f.half_w = f.half_h = 1;
    }
    return f;
}

VolumeSetup volume_setup(const RenderVolume& v, const RenderSettings& st) {
    const Grid& g = *v.grid;
    if (g.data->size() < g.bytes())
        fail("render: volume \"" + v.name + "\": voxel buffer smaller than its grid");
    VolumeSetup s;
    bool ok = true;
    s.world_to_index = inverse(v.index_to_world(), &ok);
    if (!ok) fail("render: volume \"" + v.name + "\" has a singular transform");
    v.index_bounds(s.lo, s.hi);
    for (int a = 0; a < 3; ++a) {
        s.flo[a] = static_cast<float>(s.lo[a]);
        s.fhi[a] = static_cast<float>(s.hi[a]);
        s.dims[a] = g.dims[a];
    }
    s.voxels = g.data->data();
    s.type = g.type;
    s.sy = g.dims[0];
    s.sz = static_cast<int64_t>(g.dims[0]) * g.dims[1];
    s.total_bytes = g.bytes();
    if (v.mask) {
        auto cs = v.crop.size();
        if (v.mask->size() != v.crop.voxel_count())
            fail("render: mask of volume \"" + v.name + "\" does not match its crop box");
        s.mask = v.mask->data();
        for (int a = 0; a < 3; ++a) {
            s.mdims[a] = cs[a];
            s.mlo[a] = static_cast<float>(v.crop.lo[a]);
        }
        s.msy = cs[0];
        s.msz = static_cast<int64_t>(cs[0]) * cs[1];
        s.mask_bytes = v.mask->size();
    }
    const std::string tf_key = v.tf.cache_key();
    s.lut = cached_lut(v.tf, tf_key, g, st.sample_distance, st.lut_size, !v.mask);
    s.lut_top = static_cast<float>(s.lut->n - 1);
    s.vgrid = kernel::simd_grid(s.dims, s.sy, s.sz);
    if (s.mask) s.mgrid = kernel::simd_grid(s.mdims, s.msy, s.msz);
    if (v.preintegrated || st.integrator == Integrator::Preintegrated) {
        s.seg = 2;
        s.pre = cached_preintegration(v.tf, tf_key, st.sample_distance, st.preintegration_size);
    } else if (st.integrator == Integrator::Trapezoid) {
        s.seg = 1;
    }
    s.tf = &v.tf;
    s.slope = static_cast<float>(g.rescale_slope);
    s.intercept = static_cast<float>(g.rescale_intercept);
    s.ds = static_cast<float>(st.sample_distance);
    s.inv_unit = static_cast<float>(1.0 / v.tf.unit_distance);
    s.linear = v.interpolation == Interpolation::Linear;
    // The vector path: linear interpolation of 8/16-bit or float voxels, offsets in int32,
    // and (except 8-bit, which guards its reads) x pairs that stay inside each row.
    bool type_ok = g.type == ScalarType::UInt8 || g.type == ScalarType::Int16 ||
                   g.type == ScalarType::UInt16 || g.type == ScalarType::Float32;
    brick_visibility(v, tf_key, s);
    // Nearest interpolation on the vector path too, but for pre-integration (its vector
    // classification interpolates).
    s.simd = (s.linear || s.seg == 0) && type_ok && s.total_bytes < (size_t{1} << 30) &&
             (g.type == ScalarType::UInt8 ? s.total_bytes >= 4 : g.dims[0] >= 2) &&
             (!s.mask || s.mask_bytes >= 4) &&
             (s.seg == 0 || (s.seg == 2 && s.pre->n >= 2 && s.pre->prefix_cells > 0));
    return s;
}

void aim(kernel::VolumeRays& s, const Mat4& W, const Frame& fr) {
    if (fr.parallel) {
        s.o0 = W.point(fr.pos);
        s.oR = W.vector(fr.right);
        s.oU = W.vector(fr.up);
        s.dF = W.vector(fr.fwd);
        s.dR = s.dU = {0, 0, 0};
    } else {
        s.o0 = W.point(fr.pos);
        s.oR = s.oU = {0, 0, 0};
        s.dF = W.vector(fr.fwd);
        s.dR = W.vector(fr.right);
        s.dU = W.vector(fr.up);
    }
}

void setup_volumes(const std::vector<RenderVolume>& volumes, const RenderSettings& st,
                   std::vector<VolumeSetup>& out, std::vector<KeptSetup>* kept) {
    size_t n = 0;
    for (const RenderVolume& v : volumes) {
        if (!v.grid || !v.grid->data) fail("render: volume \"" + v.name + "\" has no voxels");
        n += !v.crop.empty();
    }
    if (!kept || kept->size() != n || out.size() != n) {
        out.clear();
        out.resize(n);
        if (kept) kept->assign(n, KeptSetup{});
    }
    size_t j = 0;
    for (const RenderVolume& v : volumes) {
        if (v.crop.empty()) continue;
        if (!kept || !(*kept)[j].matches(v, st)) {
            out[j] = volume_setup(v, st);
            if (kept) (*kept)[j].keep(v, st);
        }
        if (out[j].tf != &v.tf) out[j].tf = &v.tf;
        ++j;
    }
}

}  // namespace mvr::detail
