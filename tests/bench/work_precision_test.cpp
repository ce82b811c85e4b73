// The work-precision bench in its short mode checks its own output: every scene has rows of
// every integrator with finite errors, the CSV holds them, the diagrams are written, and the
// adaptive integrator's error does not grow as the tolerance is tightened on the convergence
// scenes. No timed assertions: speed is the bench's report (docs/integrators.md), not a test.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>
#include <sstream>

#include "tests/test_util.h"
#include "ui/bench/work_precision.h"

using namespace mvr;
namespace tu = mvr::testing;

namespace {

size_t count_lines(const std::string& s) {
    size_t n = 0;
    for (char c : s) n += c == '\n';
    return n;
}

}  // namespace

TEST(WorkPrecision, ShortModeProducesEveryRowCsvAndPlots) {
    WpOptions o;
    o.quick = true;
    o.width = o.height = 32;
    o.repeats = 1;
    o.configs_dir = tu::source_path("sample_configs");
    o.out_dir = tu::temp_dir("wp");
    o.figures_dir = o.out_dir + "/img";
    std::ostringstream log;
    WpReport r = run_work_precision(o, log);

    const std::vector<std::string> names = {"step_tf",          "camera_inside", "anisotropic_spacing",
                                            "convergence_smooth", "convergence_step", "default",
                                            "overlapped",       "exploded"};
    ASSERT_EQ(r.scenes.size(), names.size());
    for (size_t i = 0; i < names.size(); ++i) EXPECT_EQ(r.scenes[i].name, names[i]);
    std::map<std::string, std::map<Integrator, int>> count;
    for (const auto& row : r.rows) {
        SCOPED_TRACE(row.scene + " " + integrator_name(row.integrator) + " " + row.setting());
        ++count[row.scene][row.integrator];
        EXPECT_TRUE(std::isfinite(row.error.rmse));
        EXPECT_TRUE(std::isfinite(row.error.max_abs));
        EXPECT_EQ(row.error.nan_count, 0u);
        EXPECT_GE(row.error.max_abs, row.error.rmse);
        EXPECT_GT(row.seconds, 0);
        EXPECT_GT(row.samples, 0u);
        EXPECT_EQ(row.repeats, 1);
        EXPECT_LE(row.error.max_abs, 1.0);
    }
    for (const auto& n : names)
        for (Integrator in : {Integrator::Exponential, Integrator::Trapezoid, Integrator::Preintegrated,
                              Integrator::Adaptive}) {
            SCOPED_TRACE(n + " " + integrator_name(in));
            EXPECT_EQ(count[n][in], in == Integrator::Adaptive ? 3 : 4);  // quick: 4 steps, 3 tolerances
        }
    for (const auto& s : r.scenes) {
        SCOPED_TRACE(s.name);
        EXPECT_FALSE(s.reference.empty());
        EXPECT_TRUE(std::isfinite(s.reference_error));
        if (s.name == "step_tf") {
            EXPECT_EQ(s.reference_ds, 0);  // the closed form
        } else {
            EXPECT_GT(s.reference_ds, 0);
        }
    }

    // The adaptive integrator: tightening the tolerance does not make the error larger (10%
    // slack), and the tightest is better than the loosest, on both convergence scenes.
    for (const char* scene : {"convergence_smooth", "convergence_step"}) {
        SCOPED_TRACE(scene);
        std::vector<const WpRow*> ad;
        for (const auto& row : r.rows)
            if (row.scene == scene && row.integrator == Integrator::Adaptive) ad.push_back(&row);
        ASSERT_EQ(ad.size(), 3u);
        for (size_t i = 1; i < ad.size(); ++i) {
            EXPECT_LT(ad[i]->tolerance, ad[i - 1]->tolerance);
            EXPECT_LE(ad[i]->error.max_abs, ad[i - 1]->error.max_abs * 1.1)
                << "tol " << ad[i]->tolerance << " vs " << ad[i - 1]->tolerance;
        }
        EXPECT_LT(ad.back()->error.max_abs, ad.front()->error.max_abs);
    }

    // The pre-integration comparison: step_tf, convergence_step and the configs at 1x, 2x, 4x.
    std::set<std::string> compared;
    for (const auto& c : r.pre) {
        compared.insert(c.scene);
        EXPECT_TRUE(c.factor == 1 || c.factor == 2 || c.factor == 4);
        EXPECT_TRUE(std::isfinite(c.cost_ratio()));
        EXPECT_GT(c.rmse_exp, 0);
    }
    EXPECT_EQ(r.pre.size(), 5u * 3u);
    EXPECT_TRUE(compared.count("step_tf"));
    EXPECT_TRUE(compared.count("default"));
    EXPECT_EQ(r.convergence.size(), 6u);
    EXPECT_EQ(r.adaptive_8x8.size(), 2u * 3u);

    std::vector<std::string> pngs = write_work_precision(r, o);
    EXPECT_EQ(pngs.size(), names.size() + 2);  // one per scene, tolerance, convergence
    for (const auto& n : names) {
        std::string png = tu::read_text(o.figures_dir + "/wp_" + n + ".png");
        ASSERT_GT(png.size(), 8u) << n;
        EXPECT_EQ(png.substr(1, 3), "PNG") << n;
    }
    EXPECT_FALSE(tu::read_text(o.figures_dir + "/wp_tolerance.png").empty());
    EXPECT_FALSE(tu::read_text(o.figures_dir + "/wp_convergence.png").empty());

    std::string csv = tu::read_text(o.out_dir + "/work_precision.csv");
    EXPECT_EQ(count_lines(csv), r.rows.size() + 1);
    EXPECT_EQ(csv.rfind("scene,integrator,setting,seconds,rmse,max_abs,samples", 0), 0u);
    for (const auto& n : names) EXPECT_NE(csv.find("\n" + n + ",adaptive,tol="), std::string::npos) << n;
    EXPECT_EQ(count_lines(tu::read_text(o.out_dir + "/preintegration.csv")), r.pre.size() + 1);
    std::string md = tu::read_text(o.out_dir + "/work_precision.md");
    EXPECT_NE(md.find("### Pre-integration"), std::string::npos);
    EXPECT_NE(r.summary().find("step_tf"), std::string::npos);
    EXPECT_NE(r.pre_table().find("step_tf"), std::string::npos);
}

TEST(WorkPrecision, PreintegrationVerdict) {
    PreComparison c;
    c.rmse_exp = 1e-2, c.rmse_pre = 5e-4;  // 20x lower
    c.t_exp = 1.0, c.t_pre = 1.2;
    EXPECT_TRUE(c.met());
    EXPECT_EQ(c.verdict().rfind("met:", 0), 0u);
    c.t_pre = 2.0;  // 2x the cost
    EXPECT_FALSE(c.met());
    EXPECT_NE(c.verdict().find("33% over 1.5x"), std::string::npos) << c.verdict();
    c.t_pre = 1.2, c.rmse_pre = 2e-3;  // only 5x lower
    EXPECT_FALSE(c.met());
    EXPECT_NE(c.verdict().find("50% short of 10x"), std::string::npos) << c.verdict();
}
