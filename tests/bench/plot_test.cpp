// The benchmark's plots on degenerate data: a range of one value, or one that rounding made a
// hair wide (the fps of one gap, `mvr bench --gaps 8`), used to loop without end.
#include <gtest/gtest.h>

#include <filesystem>

#include "tests/test_util.h"
#include "ui/bench/plot.h"

namespace tu = mvr::testing;

TEST(Plot, OneValueAndHairWideRangesAreDrawn) {
    const std::string dir = tu::temp_dir("plot");
    const double x = 8.0;
    const std::vector<std::vector<std::pair<double, double>>> cases = {
        {{x, 100.0}},                                  // one point
        {{x, 100.0}, {x, 100.0}},                      // the same point twice
        {{x, 100.0}, {x + 8 * 2.2e-16, 100.0 + 1e-13}},  // rounding apart
        {{0.0, 0.0}},                                  // zero
        {{-3.0, 1e9}, {-3.0, 1e9 * (1 + 1e-15)}},
    };
    int n = 0;
    for (bool log : {false, true})
        for (const auto& pts : cases) {
            mvr::Plot p;
            p.log_x = p.log_y = log;
            p.series.push_back({"s", {0, 0, 255}, pts});
            const std::string path = dir + "/p" + std::to_string(n++) + ".png";
            mvr::write_plot(p, path);
            EXPECT_GT(std::filesystem::file_size(path), 100u) << path;
        }
}
