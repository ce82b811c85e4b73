// The kernel's tables of a transfer function, and their caches (tables_internal.h).
#include <map>
#include <set>

#include "plugin/core/runtime_internal.h"
#include "plugin/core/tables_internal.h"

namespace mvr::detail {

using kernel::Lut;

Lut build_lut(const TransferFunction& tf, const Grid& g, double ds, int n, bool premultiplied) {
    Lut L;
    L.table = sample_tf_table(tf, g.rescale_slope, g.rescale_intercept, ds, n);
    const TfTable& t = L.table;
    L.n = t.n;
    // Padded by one entry of zeros: vector code may read a whole vector of pairs.
    L.e.assign(static_cast<size_t>(L.n + 1) * Lut::kStride, 0.0f);
    if (premultiplied) L.pm.assign(static_cast<size_t>(L.n + 1) * Lut::kPmStride, 0.0f);
    for (int i = 0; i < L.n; ++i) {
        float* e = &L.e[static_cast<size_t>(i) * Lut::kStride];
        e[0] = t.r[i], e[1] = t.g[i], e[2] = t.b[i];
        e[3] = t.alpha[i];
        e[4] = static_cast<float>(t.opacity[i]);
        e[5] = t.tau[i];
        if (!premultiplied) continue;
        float* q = &L.pm[static_cast<size_t>(i) * Lut::kPmStride];
        for (int c = 0; c < 3; ++c) q[c] = e[3] * e[c];
        q[3] = e[5];
    }
    if (L.n > 1) {
        L.scale = static_cast<float>(t.k);
        L.bias = static_cast<float>(t.k0 + 0.5);
    }
    return L;
}

std::string table_key(const std::string& tf_key, std::initializer_list<double> extra) {
    std::string key = tf_key;
    for (double x : extra) key.append(reinterpret_cast<const char*>(&x), sizeof x);
    return key;
}

std::shared_ptr<const Lut> cached_lut(const TransferFunction& tf, const std::string& tf_key, const Grid& g,
                                      double ds, int n, bool premultiplied) {
    // The sampled table's key, and the CPU's own layout choice.
    const std::string key =
        tf_table_key(tf_key, g.rescale_slope, g.rescale_intercept, ds, n) + (premultiplied ? "+pm" : "");
    return runtime().luts.get(key, [&] { return std::make_shared<const Lut>(build_lut(tf, g, ds, n, premultiplied)); });
}

std::shared_ptr<const PreintegrationTable> cached_preintegration(const TransferFunction& tf,
                                                                 const std::string& tf_key, double ds, int n) {
    const std::string key = preintegration_table_key(tf_key, ds, n);
    return runtime().preintegration.get(
        key, [&] { return std::make_shared<const PreintegrationTable>(build_preintegration_table(tf, ds, n)); });
}

}  // namespace mvr::detail

namespace mvr {

namespace {

template <typename T>
size_t bytes_of(const std::vector<T>& v) {
    return v.size() * sizeof(T);
}

size_t table_bytes(const TfTable& t) {
    return bytes_of(t.r) + bytes_of(t.g) + bytes_of(t.b) + bytes_of(t.opacity) + bytes_of(t.alpha) +
           bytes_of(t.tau) + bytes_of(t.prefix) + bytes_of(t.opaque) + bytes_of(t.qr) + bytes_of(t.qg) +
           bytes_of(t.qb) + bytes_of(t.next_opaque) + bytes_of(t.prev_opaque);
}

}  // namespace

VolumeMemory volumes_memory(const std::vector<RenderVolume>& volumes, const RenderSettings& st) {
    VolumeMemory m;
    std::set<const void*> counted;  // tables shared by several volumes count once
    for (const RenderVolume& v : volumes) {
        const std::string tf_key = v.tf.cache_key();
        const auto lut = detail::cached_lut(v.tf, tf_key, *v.grid, st.sample_distance, st.lut_size, !v.mask);
        if (counted.insert(lut.get()).second)
            m.table_bytes += bytes_of(lut->e) + bytes_of(lut->pm) + table_bytes(lut->table);
        if (v.preintegrated || st.integrator == Integrator::Preintegrated) {
            const auto pre = detail::cached_preintegration(v.tf, tf_key, st.sample_distance, st.preintegration_size);
            if (counted.insert(pre.get()).second) m.preintegration_bytes += bytes_of(pre->e) + bytes_of(pre->prefix_f);
        }
        // Per brick of kBrick^3 voxels: its stored range (2 floats), mask maximum and visibility.
        const auto cs = v.crop.size();
        size_t bricks = 1;
        for (int a = 0; a < 3; ++a) bricks *= static_cast<size_t>((cs[a] + kernel::kBrick - 1) / kernel::kBrick);
        m.brick_bytes += bricks * (2 * sizeof(float) + 2);
    }
    return m;
}

VolumeMemory volume_memory(const RenderVolume& v, const RenderSettings& st) { return volumes_memory({v}, st); }

}  // namespace mvr
