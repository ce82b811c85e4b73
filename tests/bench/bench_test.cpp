// The benchmark in its short mode checks its own output: every configuration produced a
// frame, a finite error and a CSV row, and mvr's images agree with the reference. No timed
// assertions: speed is the benchmark's report, not a test.
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include "tests/test_util.h"
#include "ui/bench/bench.h"
#include "ui/bench/scene_bench.h"

using namespace mvr;
namespace tu = mvr::testing;

TEST(Bench, ShortModeProducesEveryRowWithFiniteErrors) {
    BenchOptions o;
    o.quick = true;
    o.width = o.height = 64;
    o.frames = 2;
    o.cube_size = 24;
    o.gaps = {-0.5, 0.0, 2.0};
    o.ks = {10, 40};
    o.reference_refine = 2;
    std::ostringstream log;
    BenchReport r = run_bench(o, log);
    // 2 counts x 3 gaps x (mvr-cpu, mvr-gl, vtk-multivolume, vtk-separate)
    // + 2 K values x (mvr-cpu, mvr-gl).
    ASSERT_EQ(r.rows.size(), 2u * 3u * 4u + 2u * 2u);
    for (const auto& row : r.rows) {
        SCOPED_TRACE(row.backend + " gap " + std::to_string(row.gap));
        EXPECT_GT(row.fps, 0);
        EXPECT_TRUE(std::isfinite(row.error.rmse));
        EXPECT_EQ(row.error.nan_count, 0u);
        if (row.backend == "mvr-cpu") {
            // Agreement with the reference (2x finer here, double precision), stated: RMSE 0.02.
            // The ramp reaches opacity 1 on one face (an infinitely stiff medium), so pixels
            // whose rays graze that face differ between step sizes; at 64x64 with 24^3 cubes
            // they are many (measured RMSE 0.010-0.011).
            EXPECT_LT(row.error.rmse, 0.02) << row.error.str();
            EXPECT_GT(row.samples_per_pixel, 0);
            // The floor from the long-ray throughput measured next to this row's frames.
            EXPECT_TRUE(std::isfinite(row.floor_ms));
            EXPECT_GT(row.floor_ms, 0);
            // Which path ran how often: the cubes' rays in packets, queued where they meet one
            // cube; lanes combine samples of several cubes only where cubes overlap (here the
            // opaque ramp stops most rays before they reach the overlap); the K sweep's rays go
            // ray by ray, the touching cubes' subspaces composited directly.
            EXPECT_GT(row.rays, 0);
            EXPECT_FALSE(row.paths.empty());
            if (row.experiment == "distance") {
                EXPECT_EQ(row.packet_rays, row.rays);
                EXPECT_GT(row.queue_rays, 0);
                EXPECT_LE(row.queue_rays, row.packet_rays);
                if (row.gap >= 0) {
                    EXPECT_EQ(row.overlap_steps, 0);
                }
                EXPECT_EQ(row.direct_subspaces + row.array_subspaces, 0);
            } else {
                EXPECT_EQ(row.packet_rays, 0);
                EXPECT_GT(row.direct_subspaces, 0);
                EXPECT_EQ(row.array_subspaces, 0);
            }
        } else {
            EXPECT_EQ(row.rays, -1);
            EXPECT_TRUE(row.paths.empty());
        }
        if (row.backend == "mvr-gl") {
            EXPECT_GE(row.gl_subset_fraction, 0.0);
            EXPECT_LE(row.gl_subset_fraction, 1.0);
            // Cubes apart: every drawn pixel sees one cube alone and runs its one-volume program.
            if (row.gap >= 2) {
                EXPECT_GT(row.gl_subset_fraction, 0.5);
            }
        }
        if (row.backend == "vtk-multivolume") {
            EXPECT_LT(row.error.rmse, 0.05) << row.error.str();
        }
        if (row.backend == "mvr-gl") {
            EXPECT_LT(row.error.rmse, 0.02) << row.error.str();
        }
    }
    // The run's throughput is the median of its measurements (one at the start, one per CPU
    // round), within their range.
    EXPECT_GT(r.throughput_lo, 0);
    EXPECT_LE(r.throughput_lo, r.kernel_throughput);
    EXPECT_LE(r.kernel_throughput, r.throughput_hi);
    std::string dir = tu::temp_dir("bench");
    write_bench_csv(r, dir + "/bench.csv");
    std::string csv = tu::read_text(dir + "/bench.csv");
    size_t lines = 0;
    for (char c : csv) lines += c == '\n';
    EXPECT_EQ(lines, r.rows.size() + 1);
    plot_bench(r, dir);
    EXPECT_FALSE(tu::read_text(dir + "/fps_vs_distance_2_cubes.png").empty());
    EXPECT_FALSE(tu::read_text(dir + "/fps_vs_k.png").empty());
    EXPECT_NE(r.table().find("cpu/multi"), std::string::npos);
    EXPECT_NE(r.table().find("paths (frame 0):"), std::string::npos);
    EXPECT_NE(r.table().find("in packets"), std::string::npos);
    EXPECT_NE(csv.find(",queue_rays,"), std::string::npos);
}

TEST(Bench, TheTableSaysWhichTargetsAreMissedAndByHowMuch) {
    // One placement (2 cubes touching) whose figures miss every target of issue 5, and one
    // (2 cubes 8 apart) that meets them all: each miss is listed with its shortfall, nothing of
    // the second is.
    BenchReport r;
    auto row = [&](double gap, const char* backend, double fps) {
        BenchRow b;
        b.experiment = "distance";
        b.count = 2;
        b.gap = gap;
        b.backend = backend;
        b.fps = fps;
        b.median_ms = 1e3 / fps;
        return b;
    };
    BenchRow c = row(0, "mvr-cpu", 10);  // 100 ms
    c.floor_ms = 25;                     // 4x the floor: 33% over 3x
    c.overshoot = 1.21;                  // 10% over 1.1x
    r.rows = {c, row(0, "mvr-gl", 1.5), row(0, "vtk-multivolume", 0.2), row(0, "vtk-separate", 6.25)};
    BenchRow g = row(8, "mvr-cpu", 1000);
    g.floor_ms = 0.5;
    g.overshoot = 1.0;
    for (const BenchRow& b : {g, row(8, "mvr-gl", 200), row(8, "vtk-multivolume", 0.2), row(8, "vtk-separate", 100)})
        r.rows.push_back(b);
    const std::string t = r.table();
    EXPECT_NE(t.find("targets NOT met (6)"), std::string::npos) << t;
    for (const char* line : {"2 cubes gap 0.00: cpu/vtk-multi 50.0x < 100x (50% short)",
                             "2 cubes gap 0.00: cpu/vtk-separate 1.60x < 2x (20% short)",
                             "2 cubes gap 0.00: frame 4.00x the floor > 3x (33% over)",
                             "2 cubes gap 0.00: gl/vtk-multi 7.5x < 20x (62% short)",
                             "2 cubes gap 0.00: gl/vtk-separate 0.24x < 0.8x (70% short)",
                             "2 cubes gap 0.00: 1.21x the samples needed > 1.1x (10% over)"})
        EXPECT_NE(t.find(line), std::string::npos) << line << "\n" << t;
    EXPECT_EQ(t.find("gap 8.00:"), std::string::npos) << t;
}

#include "ui/bench/error_vs_time.h"

TEST(ErrorVsTime, ParetoFront) {
    std::vector<EvtRow> rows(4);
    rows[0].ms = 10, rows[0].error.rmse = 0.01;   // fast, rough: front
    rows[1].ms = 40, rows[1].error.rmse = 0.001;  // slow, accurate: front
    rows[2].ms = 50, rows[2].error.rmse = 0.01;   // slower and no better than 0: dominated
    rows[3].ms = 11, rows[3].error.rmse = 0.01;   // as good as 0, within the time tolerance: front
    mark_pareto_front(rows, 0.2);
    EXPECT_TRUE(rows[0].on_front);
    EXPECT_TRUE(rows[1].on_front);
    EXPECT_FALSE(rows[2].on_front);
    EXPECT_TRUE(rows[3].on_front);
    // An error lower only in the 7th digit (float summation order) is the same error: a
    // setting 1% faster with it does not push the other off the front; 0.5% lower does.
    std::vector<EvtRow> tie(2);
    tie[0].ms = 10.0, tie[0].error.rmse = 0.00177821;
    tie[1].ms = 9.9, tie[1].error.rmse = 0.00177819;
    mark_pareto_front(tie, 0.2);
    EXPECT_TRUE(tie[0].on_front);
    EXPECT_TRUE(tie[1].on_front);
    tie[1].error.rmse = 0.00177821 * 0.995;
    mark_pareto_front(tie, 0.2);
    EXPECT_FALSE(tie[0].on_front);
    EXPECT_TRUE(tie[1].on_front);
}

TEST(ErrorVsTime, QuickSweepOnASampleConfig) {
    EvtOptions o;
    o.scene = tu::source_path("sample_configs/two_cubes.json");
    o.quick = true;
    o.width = o.height = 48;
    o.repeats = 1;
    o.reference_refine = 2;
    std::ostringstream log;
    EvtReport r = run_error_vs_time(o, log);
    ASSERT_GE(r.rows.size(), 4u);
    int defaults = 0;
    for (const auto& row : r.rows) {
        EXPECT_TRUE(std::isfinite(row.error.rmse)) << row.name;
        EXPECT_GT(row.ms, 0) << row.name;
        defaults += row.is_default;
    }
    EXPECT_EQ(defaults, 1);
    // (No monotonicity check in the step: the cubes' ramp reaches opacity 1 on a face, a
    // stiff medium whose grazing rays make the error non-monotone in the step.)
    std::string dir = tu::temp_dir("evt");
    write_evt_csv(r, dir + "/e.csv");
    size_t lines = 0;
    for (char c : tu::read_text(dir + "/e.csv")) lines += c == '\n';
    EXPECT_EQ(lines, r.rows.size() + 1);
    plot_evt(r, dir + "/e.png");
    EXPECT_FALSE(tu::read_text(dir + "/e.png").empty());
}

// `mvr bench --scene`: every backend renders the scene (the small phantom with its tissue
// masks), mvr's pictures agree with the reference, VTK's rows run too (their error is the
// report's, not asserted: VTK's cut inputs have fringes), and the files are written.
TEST(SceneBench, EveryBackendRendersTheScene) {
    const std::string dir = tu::temp_dir("scene_bench");
    tu::write_text(dir + "/s.json", R"({"data": {"ct": "phantom", "phantom": {"size": 48}},
        "render": {"size": [64, 64]}})");
    SceneBenchOptions o;
    o.scene = dir + "/s.json";
    o.frames = 2;
    o.rounds = 2;
    o.out_dir = dir + "/out";
    std::ostringstream log;
    SceneBenchReport r = run_scene_bench(o, log);
    write_scene_bench(r, o);
    ASSERT_EQ(r.rows.size(), 4u) << log.str();
    EXPECT_EQ(r.volumes, 3u);
    for (const auto& row : r.rows) {
        SCOPED_TRACE(row.backend);
        ASSERT_TRUE(row.ran) << row.note;
        EXPECT_GT(row.fps, 0);
        EXPECT_GT(row.lo_ms, 0);
        EXPECT_LE(row.lo_ms, row.hi_ms) << "the rounds' spread";
        EXPECT_TRUE(std::isfinite(row.error.rmse));
        EXPECT_EQ(row.error.nan_count, 0u);
        if (row.backend.rfind("mvr-", 0) == 0) {
            EXPECT_LT(row.error.rmse, 0.01) << row.error.str();
        }
    }
    // Every backend drew the phantom: a tenth of its frame-0 picture is lit.
    ASSERT_EQ(r.pictures.size(), 1u + r.rows.size());
    for (const auto& [name, pic] : r.pictures) {
        size_t lit = 0;
        for (size_t q = 0; q < pic.pixel_count(); ++q) lit += pic.rgba[q * 4] + pic.rgba[q * 4 + 1] > 0.1f;
        EXPECT_GT(lit, pic.pixel_count() / 10) << name;
    }
    const std::string table = r.table();
    EXPECT_NE(table.find("mvr-cpu / vtk-labelmap"), std::string::npos) << table;
    EXPECT_TRUE(tu::read_text(o.out_dir + "/bench_scene_s.csv").find("vtk-multivolume") != std::string::npos);
    EXPECT_FALSE(tu::read_text(o.out_dir + "/bench_scene_s_reference.png").empty());

    // Moved tissues: a label map cannot hold them, and the row says so instead of running.
    tu::write_text(dir + "/moved.json", R"({"data": {"ct": "phantom", "phantom": {"size": 48}},
        "tissues": [{"name": "bone", "labels": [31, 32, 33, 34, 35, 36, 37], "transfer_function": "preset:ct-bone",
                     "transform": {"translate": [30, 0, 0]}}],
        "render": {"size": [48, 48]}})");
    o.scene = dir + "/moved.json";
    o.frames = 1;
    o.rounds = 1;
    o.backends = {"mvr-cpu", "vtk-labelmap"};
    r = run_scene_bench(o, log);
    ASSERT_EQ(r.rows.size(), 2u);
    EXPECT_TRUE(r.rows[0].ran);
    EXPECT_FALSE(r.rows[1].ran);
    EXPECT_NE(r.rows[1].note.find("label map"), std::string::npos) << r.rows[1].note;
}
