#include "plugin/vtk/gl/grid_pack.h"

#include <algorithm>
#include <cstring>

#include "plugin/base/error.h"
#include "plugin/vtk/gl/mask_atlas.h"

namespace mvr::gl {

void GridPacker::clear() {
    key_.clear();
    key_max_ = 0;
    sources_.clear();
    packed_.clear();
    volumes_.clear();
    out_.clear();
}

const std::vector<const RenderVolume*>& GridPacker::pack(const std::vector<const RenderVolume*>& vols,
                                                         int max_size) {
    // The source grids in order of first use, each with the union of its volumes' boxes.
    std::vector<std::pair<const Grid*, std::array<int, 6>>> key;
    std::map<const Grid*, size_t> at;
    for (const RenderVolume* v : vols) {
        auto [it, fresh] = at.emplace(v->grid.get(), key.size());
        if (fresh) {
            key.push_back({v->grid.get(), {v->crop.lo[0], v->crop.lo[1], v->crop.lo[2],
                                           v->crop.hi[0], v->crop.hi[1], v->crop.hi[2]}});
            continue;
        }
        auto& b = key[it->second].second;
        for (int a = 0; a < 3; ++a) {
            b[a] = std::min(b[a], v->crop.lo[a]);
            b[a + 3] = std::max(b[a + 3], v->crop.hi[a]);
        }
    }
    if (key != key_ || max_size != key_max_) {
        std::map<const Grid*, Source> sources;
        for (const RenderVolume* v : vols) {
            Source& s = sources[v->grid.get()];
            if (s.grid) continue;
            const auto& b = key[at[v->grid.get()]].second;
            s.grid = v->grid;
            s.box.lo = {b[0], b[1], b[2]};
            s.box.hi = {b[3], b[4], b[5]};
        }
        // Groups of one scalar type and rescale (the texture format and the tables' mapping
        // are per grid), in order of first use; boxes that fit with their border.
        struct Group {
            ScalarType type;
            double slope, intercept;
            std::vector<Source*> members;
        };
        std::vector<Group> groups;
        for (const auto& k : key) {
            Source& s = sources[k.first];
            auto size = s.box.size();
            bool fits = true;
            for (int a = 0; a < 3; ++a) fits &= size[a] + 2 <= max_size;
            if (!fits) continue;
            const Grid& g = *s.grid;
            auto gi = std::find_if(groups.begin(), groups.end(), [&](const Group& gr) {
                return gr.type == g.type && gr.slope == g.rescale_slope &&
                       gr.intercept == g.rescale_intercept;
            });
            if (gi == groups.end()) {
                groups.push_back({g.type, g.rescale_slope, g.rescale_intercept, {}});
                gi = std::prev(groups.end());
            }
            gi->members.push_back(&s);
        }
        std::vector<std::shared_ptr<const Grid>> packed;
        for (const Group& gr : groups) {
            std::vector<std::array<int, 3>> sizes;
            for (const Source* s : gr.members) {
                auto sz = s->box.size();
                sizes.push_back({sz[0] + 2, sz[1] + 2, sz[2] + 2});
            }
            AtlasLayout layout = pack_atlas(sizes, max_size);
            const size_t first = packed.size();
            std::vector<std::shared_ptr<Grid>> made;
            for (const auto& ps : layout.pages) {
                auto g = std::make_shared<Grid>();
                g->dims = ps;
                g->type = gr.type;
                g->rescale_slope = gr.slope;
                g->rescale_intercept = gr.intercept;
                g->index_to_world = Mat4::identity();  // the volumes' transforms place them
                g->allocate();                         // zeros between the boxes (never read)
                made.push_back(g);
            }
            const size_t es = scalar_size(gr.type);
            for (size_t i = 0; i < gr.members.size(); ++i) {
                Source& s = *gr.members[i];
                const AtlasPlacement& pl = layout.placements[i];
                Grid& dst = *made[pl.page];
                const Grid& src = *s.grid;
                const auto& sz = sizes[i];
                // Packed voxel offset + (d) holds source voxel box.lo - 1 + d, clamped into
                // the source grid.
                for (int a = 0; a < 3; ++a) s.shift[a] = pl.offset[a] + 1 - s.box.lo[a];
                for (int dz = 0; dz < sz[2]; ++dz) {
                    const int k = std::clamp(s.box.lo[2] - 1 + dz, 0, src.dims[2] - 1);
                    for (int dy = 0; dy < sz[1]; ++dy) {
                        const int j = std::clamp(s.box.lo[1] - 1 + dy, 0, src.dims[1] - 1);
                        uint8_t* out = dst.data->data() +
                                       dst.index(pl.offset[0], pl.offset[1] + dy, pl.offset[2] + dz) * es;
                        const int i0 = s.box.lo[0] - 1, i1 = s.box.hi[0] + 1;
                        // The row's inner part in one copy, the border voxels clamped.
                        const int a0 = std::max(i0, 0), a1 = std::min(i1, src.dims[0] - 1);
                        const uint8_t* row = src.data->data() + src.index(0, j, k) * es;
                        for (int x = i0; x < a0; ++x) std::memcpy(out + (x - i0) * es, row, es);
                        std::memcpy(out + (a0 - i0) * es, row + a0 * es, (a1 - a0 + 1) * es);
                        for (int x = a1 + 1; x <= i1; ++x)
                            std::memcpy(out + (x - i0) * es, row + (src.dims[0] - 1) * es, es);
                    }
                }
                s.packed = static_cast<int>(first + pl.page);
            }
            for (auto& g : made) packed.push_back(std::move(g));
        }
        for (auto it = sources.begin(); it != sources.end();)
            it = it->second.packed < 0 ? sources.erase(it) : std::next(it);
        key_ = std::move(key);
        key_max_ = max_size;
        sources_ = std::move(sources);
        packed_ = std::move(packed);
    }

    // The volumes, those on packed grids rewritten: packed index q = source index + shift,
    // so world = transform * index_to_world * translate(-shift) * q.
    volumes_.clear();
    volumes_.reserve(vols.size());
    for (const RenderVolume* v : vols) {
        RenderVolume r = *v;
        auto it = sources_.find(v->grid.get());
        if (it != sources_.end()) {
            const Source& s = it->second;
            const auto& sh = s.shift;
            r.transform = v->transform * v->grid->index_to_world *
                          Mat4::translate({double(-sh[0]), double(-sh[1]), double(-sh[2])});
            r.grid = packed_[s.packed];
            for (int a = 0; a < 3; ++a) {
                r.crop.lo[a] += sh[a];
                r.crop.hi[a] += sh[a];
            }
        }
        volumes_.push_back(std::move(r));
    }
    out_.clear();
    for (const auto& r : volumes_) out_.push_back(&r);
    return out_;
}

}  // namespace mvr::gl
