#include "ui/scene/builders.h"

#include <cmath>

namespace mvr {

CubesScene make_cubes(const CubesDesc& d) {
    CubesScene s;
    s.grid = std::make_shared<Grid>();
    Grid& g = *s.grid;
    g.dims = {d.size, d.size, d.size};
    g.type = ScalarType::UInt8;
    g.rescale_slope = 1.0 / 255.0;  // stored 0..255 is the scalar 0..1
    g.index_to_world = Mat4{};
    g.allocate();
    uint8_t* p = g.as<uint8_t>();
    for (int k = 0; k < d.size; ++k)
        for (int j = 0; j < d.size; ++j)
            for (int i = 0; i < d.size; ++i)
                p[g.index(i, j, k)] =
                    static_cast<uint8_t>(std::lround(255.0 * i / (d.size - 1)));
    static const double kColors[][3] = {{0.9, 0.25, 0.2}, {0.25, 0.8, 0.3}, {0.25, 0.45, 0.95},
                                        {0.9, 0.8, 0.2},  {0.8, 0.3, 0.85}, {0.2, 0.8, 0.85}};
    const double step = (d.size - 1) * (1.0 + d.gap);
    for (int c = 0; c < d.count; ++c) {
        RenderVolume v;
        v.name = "cube" + std::to_string(c + 1);
        v.grid = s.grid;
        v.crop = IndexBox::whole(g);
        std::array<double, 3> col;
        if (static_cast<size_t>(c) < d.colors.size())
            col = d.colors[static_cast<size_t>(c)];
        else
            col = {kColors[c % 6][0], kColors[c % 6][1], kColors[c % 6][2]};
        v.tf.name = v.name;
        v.tf.color = {{0.0, col[0], col[1], col[2]}, {1.0, col[0], col[1], col[2]}};
        v.tf.opacity = {{0.0, 0.0}, {1.0, 1.0}};
        v.tf.unit_distance = 1.0;
        v.transform = Mat4::translate({c * step, c * step, c * step});
        s.volumes.push_back(v);
    }
    return s;
}

}  // namespace mvr
