// The benchmark: mvr's backends against VTK's vtkMultiVolume (and VTK's separate volumes, the
// speed bound where they are correct) on the paper's cube experiments, in one process and on
// one GL, every frame time reported with the image's error against a reference image.
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include "plugin/core/image.h"

namespace mvr {

struct BenchOptions {
    bool quick = false;  // CI: small images, few frames, fewer placements
    int width = 512, height = 512;
    int frames = 10;     // timed frames per configuration; the camera moves between them
    int cube_size = 100;
    std::vector<int> counts{2, 3};
    std::vector<double> gaps{-0.5, 0.0, 0.5, 1.0, 2.0, 4.0, 8.0};  // cube sizes
    std::vector<int> ks{10, 20, 30, 40, 50, 60, 70, 80, 90, 100};
    int default_k = 40;
    // The placements with the CPU's sample array for every ray (RenderSettings::sample_array)
    // instead of its packets; the K sweep always uses the array (K exists only there).
    bool sample_array = false;
    bool vtk = true;  // VTK's own mapper (needs an X display)
    // Which of mvr-cpu, mvr-gl, vtk-multivolume, vtk-separate run (empty: all).
    std::vector<std::string> backends;
    bool runs(const std::string& backend) const;
    int reference_refine = 4;
    std::string out_dir = "bench_out";
};

struct BenchRow {
    std::string experiment;  // "distance" or "k-sweep"
    int count = 0;
    double gap = 0;
    std::string backend;     // mvr-cpu, vtk-multivolume, vtk-separate
    int k = 0;
    int width = 0, height = 0, frames = 0;
    double median_ms = 0, fps = 0;
    double samples_per_pixel = -1;  // -1: not known (VTK)
    double floor_ms = -1;           // mvr-cpu: samples / measured kernel throughput
    double overshoot = -1;          // mvr-cpu: samples taken / samples inside before termination
    ImageError error;               // frame 0 against the reference image
    bool correct = true;            // false: a known-wrong picture (separate volumes overlapping)
    // Which paths frame 0 took (issue 5: the bench reports which path ran how often). mvr-cpu:
    // rays, in packets (of them queued), ray by ray; lane steps that combined samples of
    // several volumes; the per-ray path's subspaces composited directly (one volume) and
    // through the sample array. -1 where not known (the other backends).
    long long rays = -1, packet_rays = -1, queue_rays = -1, overlap_steps = -1;
    long long direct_subspaces = -1, array_subspaces = -1;
    std::string paths;  // mvr-cpu: RenderStats::paths()
    // mvr-gl: the share of the drawn pixels that ran a program of fewer volumes than the
    // scene's (tiles only those volumes project to); -1 elsewhere.
    double gl_subset_fraction = -1;
};

struct BenchReport {
    std::vector<BenchRow> rows;
    std::string machine;          // CPU, threads, GL renderer
    double kernel_throughput = 0;  // samples per second on long rays (mvr-cpu): the median of
                                   // the run's measurements (each placement's floor uses its own)
    double throughput_lo = 0, throughput_hi = 0;  // their range
    std::string table() const;     // fps and ratios to VTK, targets met or by how much not
};

BenchReport run_bench(const BenchOptions& options, std::ostream& log);
void write_bench_csv(const BenchReport& r, const std::string& path);
// fps against gap (one panel per cube count), like the paper's figures 2 and 3, and fps
// against K, like figure 4. Log-scale fps.
void plot_bench(const BenchReport& r, const std::string& dir);

}  // namespace mvr
