// Minimal line/scatter plots written as PNG (OpenCV drawing): enough for the benchmark's
// fps-vs-distance, fps-vs-K and error-vs-time figures, with log axes.
#pragma once

#include <array>
#include <string>
#include <vector>

namespace mvr {

struct PlotSeries {
    std::string name;
    std::array<int, 3> rgb{0, 0, 0};
    std::vector<std::pair<double, double>> points;  // (x, y); non-positive values skipped on log axes
    bool lines = true;
    bool markers = true;
    bool dashed = false;
};

struct Plot {
    std::string title, xlabel, ylabel;
    bool log_x = false, log_y = false;
    std::vector<PlotSeries> series;
    int width = 800, height = 520;
};

void write_plot(const Plot& p, const std::string& path);

}  // namespace mvr
