// Error against run time: one scene rendered with a sweep of settings (sample distance, K,
// interpolation, precision), each timed and compared with the reference image, reported as a
// table, a CSV and a log-log plot with the Pareto front marked.
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include "plugin/core/image.h"

namespace mvr {

struct EvtOptions {
    std::string scene = "default";
    int width = 256, height = 256;
    int repeats = 3;   // timed renders per setting (median)
    int reference_refine = 8;
    bool quick = false;  // CI: fewer settings, smaller image
    std::string out_dir = "bench_out";
};

struct EvtRow {
    std::string name;        // e.g. "ds 0.5 vox, K 32, linear, float"
    double ds_voxels = 0;    // sample distance in voxels of the scene's grid
    int k = 0;
    std::string interpolation, precision;
    double ms = 0;
    ImageError error;
    bool is_default = false;
    bool on_front = false;
};

struct EvtReport {
    std::string scene;
    std::vector<EvtRow> rows;
    std::string table() const;
};

EvtReport run_error_vs_time(const EvtOptions& o, std::ostream& log);
void write_evt_csv(const EvtReport& r, const std::string& path);
void plot_evt(const EvtReport& r, const std::string& path);
// Marks the Pareto front: a setting is dominated when another has no larger error and is
// faster by more than `time_tolerance` (timings on a shared 2-core machine vary by +-20%), or
// has a lower error and is faster at all. Errors within 0.1% of each other count as equal:
// settings that change only the order of float sums (K) differ in the 7th digit.
constexpr double kSameError = 1e-3;
void mark_pareto_front(std::vector<EvtRow>& rows, double time_tolerance = 0.2);

}  // namespace mvr
