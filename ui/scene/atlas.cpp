#include "ui/scene/atlas.h"

#include <algorithm>
#include <map>
#include <set>

#include "plugin/base/error.h"
#include "loaders/labels/labels.h"
#include "transfer_functions/presets.h"

namespace mvr {

namespace {

std::set<int64_t> labels_present(const Grid& g) {
    std::set<int64_t> out;
    std::vector<bool> seen8(65536, false);
    for (size_t v = 0; v < g.voxel_count(); ++v) {
        int64_t l = static_cast<int64_t>(g.stored(v));
        if (l >= 0 && l < 65536) {
            if (seen8[static_cast<size_t>(l)]) continue;
            seen8[static_cast<size_t>(l)] = true;
        }
        out.insert(l);
    }
    out.erase(0);
    return out;
}

}  // namespace

std::vector<TissueDesc> atlas_tissues(const Grid& labels, const std::vector<LabelInfo>& names,
                                      bool phantom) {
    std::map<int, const LabelInfo*> info;
    for (const auto& n : names) info[n.value] = &n;
    std::map<int, std::string> group;  // label -> phantom group
    if (phantom)
        for (const auto& g : phantom_label_groups())
            for (int l : g.labels) group[l] = g.name;
    std::vector<TissueDesc> out;
    for (int64_t l : labels_present(labels)) {
        if (phantom && !group.count(static_cast<int>(l))) continue;  // skin and fat
        TissueDesc t;
        auto it = info.find(static_cast<int>(l));
        // Other label maps: the group of data/label_groups.tsv (it used to be "organs" for
        // every label); background, skin and fat are left out as for the phantom.
        std::string g = phantom ? group[static_cast<int>(l)] : "organs";
        if (!phantom) {
            LabelInfo li;
            if (it != info.end()) li = *it->second;
            li.value = static_cast<int>(l);
            g = group_label(li).group;
            if (g == "skip") continue;
        }
        t.name = it != info.end() && !it->second->name.empty() ? it->second->name : "label_" + std::to_string(l);
        t.labels = {static_cast<int>(l)};
        std::string preset_name = g == "bone"     ? "ct-bone"
                                  : g == "muscle" ? "ct-muscle"
                                  : g == "lungs"  ? "ct-lung"
                                                  : "ct-soft-tissue";
        t.tf = preset(preset_name);
        // Keep the preset's opacity, paint it in the label's colour.
        if (it != info.end()) {
            auto c = it->second->color;
            t.tf.color = {{0, c[0], c[1], c[2]}, {1, c[0], c[1], c[2]}};
        }
        // The published presets are made for whole bodies: 10% of their opacity lets the
        // parcels be seen through one another.
        for (auto& p : t.tf.opacity) p.a *= 0.1;
        t.tf_source = "preset:" + preset_name + " x0.1 opacity, label colour";
        out.push_back(t);
    }
    return out;
}

void split_into_parcels(RenderPlan& plan, int parcels) {
    if (parcels <= 1) return;
    std::vector<RenderVolume> volumes;
    std::vector<PlanEntry> entries;
    size_t vi = 0;
    for (const auto& e : plan.entries) {
        if (!e.kept) {
            entries.push_back(e);
            continue;
        }
        const RenderVolume& v = plan.volumes[vi++];
        if (!v.mask) {
            volumes.push_back(v);
            entries.push_back(e);
            continue;
        }
        auto s = v.crop.size();
        for (int p = 0; p < parcels; ++p) {
            // Slab [z0, z1) of the crop box (local z).
            int z0 = s[2] * p / parcels, z1 = s[2] * (p + 1) / parcels;
            IndexBox bb;
            bb.lo = {1 << 30, 1 << 30, 1 << 30};
            bb.hi = {-1, -1, -1};
            size_t count = 0;
            for (int k = z0; k < z1; ++k)
                for (int j = 0; j < s[1]; ++j)
                    for (int i = 0; i < s[0]; ++i)
                        if ((*v.mask)[(static_cast<size_t>(k) * s[1] + j) * s[0] + i] == 255) {
                            int c[3] = {i, j, k};
                            for (int a = 0; a < 3; ++a) bb.lo[a] = std::min(bb.lo[a], c[a]), bb.hi[a] = std::max(bb.hi[a], c[a]);
                            ++count;
                        }
            if (!count) continue;
            // Pad by one voxel inside the crop box, in local coordinates.
            for (int a = 0; a < 3; ++a) {
                bb.lo[a] = std::max(0, bb.lo[a] - 1);
                bb.hi[a] = std::min(s[a] - 1, bb.hi[a] + 1);
            }
            // Only this slab's own voxels in its mask, so parcels never overlap.
            auto ps = bb.size();
            auto mask = std::make_shared<std::vector<uint8_t>>(bb.voxel_count(), uint8_t{0});
            for (int k = 0; k < ps[2]; ++k) {
                int lk = bb.lo[2] + k;
                if (lk < z0 || lk >= z1) continue;
                for (int j = 0; j < ps[1]; ++j)
                    for (int i = 0; i < ps[0]; ++i)
                        (*mask)[(static_cast<size_t>(k) * ps[1] + j) * ps[0] + i] =
                            (*v.mask)[(static_cast<size_t>(lk) * s[1] + bb.lo[1] + j) * s[0] + bb.lo[0] + i];
            }
            RenderVolume pv = v;
            pv.name = v.name + "_p" + std::to_string(p + 1);
            for (int a = 0; a < 3; ++a) {
                pv.crop.lo[a] = v.crop.lo[a] + bb.lo[a];
                pv.crop.hi[a] = v.crop.lo[a] + bb.hi[a];
            }
            pv.mask = mask;
            PlanEntry pe = e;
            pe.name = pv.name;
            pe.crop = pv.crop;
            pe.label_voxels = count;
            pe.mask_bytes = mask->size();
            pv.world_bounds(&pe.world_lo, &pe.world_hi);
            volumes.push_back(pv);
            entries.push_back(pe);
        }
    }
    plan.mask_bytes = 0;
    for (const auto& e : entries)
        if (e.kept) plan.mask_bytes += e.mask_bytes;
    plan.volumes = std::move(volumes);
    plan.entries = std::move(entries);
}

}  // namespace mvr
