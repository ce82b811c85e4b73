#include "tissue_split.h"

#include <algorithm>
#include <limits>
#include <unordered_map>

#include "plugin/base/error.h"

namespace mvr {

namespace {

template <typename T>
void first_pass(const Grid& g, const std::unordered_map<int64_t, int>& owner,
                std::vector<TissueSplit>& out, std::map<int64_t, size_t>& hist) {
    const T* d = g.as<T>();
    // A dense histogram for 8- and 16-bit labels; sparse for wider types.
    constexpr bool kDense = sizeof(T) <= 2;
    constexpr int64_t kMin = std::numeric_limits<T>::min();
    std::vector<size_t> dense(kDense ? (size_t{1} << (8 * sizeof(T))) : 0, 0);
    std::unordered_map<int64_t, size_t> counts;
    for (int k = 0; k < g.dims[2]; ++k)
        for (int j = 0; j < g.dims[1]; ++j) {
            const T* row = d + g.index(0, j, k);
            T last = row[0];
            int64_t last_owner = -2;
            for (int i = 0; i < g.dims[0]; ++i) {
                T v = row[i];
                if constexpr (kDense)
                    ++dense[static_cast<size_t>(static_cast<int64_t>(v) - kMin)];
                else
                    ++counts[static_cast<int64_t>(v)];
                if (v != last || last_owner == -2) {
                    auto it = owner.find(static_cast<int64_t>(v));
                    last_owner = it == owner.end() ? -1 : it->second;
                    last = v;
                }
                if (last_owner < 0) continue;
                TissueSplit& t = out[static_cast<size_t>(last_owner)];
                ++t.voxels;
                t.crop.lo[0] = std::min(t.crop.lo[0], i);
                t.crop.hi[0] = std::max(t.crop.hi[0], i);
                t.crop.lo[1] = std::min(t.crop.lo[1], j);
                t.crop.hi[1] = std::max(t.crop.hi[1], j);
                t.crop.lo[2] = std::min(t.crop.lo[2], k);
                t.crop.hi[2] = std::max(t.crop.hi[2], k);
            }
        }
    for (const auto& kv : counts) hist[kv.first] = kv.second;
    for (size_t i = 0; i < dense.size(); ++i)
        if (dense[i]) hist[static_cast<int64_t>(i) + kMin] = dense[i];
}

template <typename T>
void build_mask(const Grid& g, const std::vector<int>& labels, TissueSplit& t) {
    auto s = t.crop.size();
    t.mask = std::make_shared<std::vector<uint8_t>>(t.crop.voxel_count(), uint8_t{0});
    const T* d = g.as<T>();
    std::vector<int64_t> sorted(labels.begin(), labels.end());
    std::sort(sorted.begin(), sorted.end());
    uint8_t* m = t.mask->data();
    for (int k = 0; k < s[2]; ++k)
        for (int j = 0; j < s[1]; ++j) {
            const T* row = d + g.index(t.crop.lo[0], t.crop.lo[1] + j, t.crop.lo[2] + k);
            uint8_t* mrow = m + (static_cast<size_t>(k) * s[1] + j) * s[0];
            for (int i = 0; i < s[0]; ++i)
                mrow[i] = std::binary_search(sorted.begin(), sorted.end(),
                                             static_cast<int64_t>(row[i]))
                              ? 255
                              : 0;
        }
}

template <typename F>
void dispatch_int(ScalarType t, F&& f) {
    switch (t) {
        case ScalarType::UInt8: f(uint8_t{}); break;
        case ScalarType::Int8: f(int8_t{}); break;
        case ScalarType::UInt16: f(uint16_t{}); break;
        case ScalarType::Int16: f(int16_t{}); break;
        case ScalarType::UInt32: f(uint32_t{}); break;
        case ScalarType::Int32: f(int32_t{}); break;
        default: fail(std::string("label map has ") + scalar_name(t) +
                      " voxels; a label map must hold integers");
    }
}

}  // namespace

SplitResult split_tissues(const Grid& labels, const std::vector<TissueLabels>& tissues) {
    if (!labels.data || labels.data->size() < labels.bytes()) fail("label map has no voxels");
    SplitResult r;
    std::unordered_map<int64_t, int> owner;
    for (size_t t = 0; t < tissues.size(); ++t) {
        for (int l : tissues[t].labels) {
            auto it = owner.find(l);
            if (it != owner.end() && it->second != static_cast<int>(t))
                fail("label " + std::to_string(l) + " is in two tissues: \"" +
                     tissues[static_cast<size_t>(it->second)].name + "\" and \"" +
                     tissues[t].name + "\"");
            owner[l] = static_cast<int>(t);
        }
        TissueSplit s;
        s.name = tissues[t].name;
        s.labels = tissues[t].labels;
        s.crop.lo = {labels.dims[0], labels.dims[1], labels.dims[2]};
        s.crop.hi = {-1, -1, -1};
        r.tissues.push_back(std::move(s));
    }
    dispatch_int(labels.type, [&](auto tag) {
        using T = decltype(tag);
        first_pass<T>(labels, owner, r.tissues, r.histogram);
    });
    for (size_t t = 0; t < tissues.size(); ++t) {
        TissueSplit& s = r.tissues[t];
        for (int l : s.labels)
            if (!r.histogram.count(l)) s.absent_labels.push_back(l);
        if (s.voxels == 0) {
            s.crop = IndexBox{};
            continue;
        }
        for (int a = 0; a < 3; ++a) {
            s.crop.lo[a] = std::max(0, s.crop.lo[a] - 1);
            s.crop.hi[a] = std::min(labels.dims[a] - 1, s.crop.hi[a] + 1);
        }
        if (tissues[t].build_mask) {
            dispatch_int(labels.type, [&](auto tag) {
                using T = decltype(tag);
                build_mask<T>(labels, s.labels, s);
            });
        }
    }
    for (const auto& kv : r.histogram)
        if (kv.first != 0 && !owner.count(kv.first)) r.unassigned.push_back(kv.first);
    return r;
}

}  // namespace mvr
