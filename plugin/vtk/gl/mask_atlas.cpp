#include "plugin/vtk/gl/mask_atlas.h"

#include <algorithm>
#include <numeric>

#include "plugin/base/error.h"

namespace mvr::gl {

std::string AtlasLayout::str() const {
    std::string s;
    for (size_t p = 0; p < pages.size(); ++p)
        s += "page " + std::to_string(p) + ": " + std::to_string(pages[p][0]) + "x" +
             std::to_string(pages[p][1]) + "x" + std::to_string(pages[p][2]) + "\n";
    return s;
}

AtlasLayout pack_atlas(const std::vector<std::array<int, 3>>& sizes, int max_size) {
    AtlasLayout out;
    out.placements.resize(sizes.size());
    if (sizes.empty()) return out;
    // The footprint of every page: the widest and the tallest box (a CT's big tissues span
    // most of its slices, the small ones fill rows beside each other).
    int W = 1, H = 1;
    for (const auto& s : sizes) {
        for (int a = 0; a < 3; ++a)
            if (s[a] < 1 || s[a] > max_size)
                fail("mask of " + std::to_string(s[0]) + "x" + std::to_string(s[1]) + "x" +
                     std::to_string(s[2]) + " voxels does not fit a 3D texture (at most " +
                     std::to_string(max_size) + " per axis)");
        W = std::max(W, s[0]);
        H = std::max(H, s[1]);
    }
    std::vector<size_t> order(sizes.size());
    std::iota(order.begin(), order.end(), size_t{0});
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
        if (sizes[a][2] != sizes[b][2]) return sizes[a][2] > sizes[b][2];
        return sizes[a][1] > sizes[b][1];
    });
    int page = -1;
    int z = 0, layer_depth = 0;  // current layer: starts at z, as deep as its first box
    int y = 0, row_height = 0;   // current row within the layer
    int x = 0;                   // next free x in the row
    auto new_page = [&] {
        ++page;
        out.pages.push_back({W, H, 0});
        z = layer_depth = y = row_height = x = 0;
    };
    new_page();
    for (size_t i : order) {
        const auto& s = sizes[i];
        bool placed = false;
        while (!placed) {
            const bool layer_open = layer_depth > 0;
            if (layer_open && s[2] <= layer_depth) {
                if (x + s[0] <= W && y + s[1] <= H) {  // beside the row's last box
                    placed = true;
                } else if (y + row_height + s[1] <= H) {  // a new row in this layer
                    y += row_height;
                    row_height = 0;
                    x = 0;
                    placed = true;
                }
            }
            if (!placed) {
                // A new layer behind the current one, or a new page.
                int nz = z + layer_depth;
                if (nz + s[2] > max_size) {
                    new_page();
                    nz = 0;
                }
                z = nz;
                layer_depth = s[2];
                y = row_height = x = 0;
                placed = true;
            }
        }
        out.placements[i].page = page;
        out.placements[i].offset = {x, y, z};
        x += s[0];
        row_height = std::max(row_height, s[1]);
        out.pages[page][2] = std::max(out.pages[page][2], z + s[2]);
    }
    return out;
}

}  // namespace mvr::gl
