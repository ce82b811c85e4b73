// The kernel's tables of a transfer function, and their caches (tables_internal.h).
#include <map>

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
