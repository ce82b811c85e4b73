// The integrators of issue 6 on the CPU backend: convergence orders, pre-integration on the
// step transfer function, the adaptive integrator's error against its tolerance, and every
// integrator on every stability case (defined results within the case's tolerance).
#include <gtest/gtest.h>

#include <cstdio>

#include "plugin/core/image.h"
#include "ui/scene/convergence.h"
#include "ui/scene/stability.h"

using namespace mvr;

namespace {

const ConvergenceCurve& curve(const std::vector<ConvergenceCurve>& cs, const char* tf, Integrator in) {
    for (const auto& c : cs)
        if (c.tf == tf && c.integrator == in) return c;
    throw std::runtime_error("no curve");
}

}  // namespace

TEST(Integrators, ObservedOrdersMatchWhatTheMethodsPromise) {
    auto cs = measure_convergence();
    std::printf("%s", convergence_table(cs).c_str());
    ASSERT_EQ(cs.size(), 6u);
    for (const auto& c : cs) {
        EXPECT_TRUE(c.passed) << c.tf << " " << integrator_name(c.integrator) << ": order " << c.observed
                              << ", expected " << c.expected;
        for (double e : c.errors) EXPECT_TRUE(std::isfinite(e));
    }
    // Pre-integration on the step TF at the coarse steps: at least 10x lower error.
    const auto& ex = curve(cs, "step", Integrator::Exponential);
    const auto& pre = curve(cs, "step", Integrator::Preintegrated);
    for (size_t i = 0; i < 2; ++i)
        EXPECT_LE(pre.errors[i] * 10, ex.errors[i]) << "ds " << ex.steps[i];
}

TEST(Integrators, AdaptiveErrorFollowsTheTolerance) {
    // (Below 1e-5 the step scene's reference, first order at the step, is no longer exact
    // enough to measure against.)
    const std::vector<double> tols = {1e-2, 1e-3, 1e-4};
    auto rows = measure_adaptive(tols);
    std::printf("%s", adaptive_table(rows).c_str());
    ASSERT_EQ(rows.size(), 2 * tols.size());
    for (size_t i = 0; i < rows.size(); ++i) {
        EXPECT_LE(rows[i].error, rows[i].tolerance) << rows[i].tf << " tol " << rows[i].tolerance;
        if (i % tols.size() > 0) {
            // A tighter tolerance never costs accuracy and never saves samples (at loose
            // tolerances the step cap of half a voxel, not the error control, sets the steps).
            EXPECT_LE(rows[i].error, rows[i - 1].error * 1.0001) << rows[i].tf << " tol " << rows[i].tolerance;
            EXPECT_GE(rows[i].samples, rows[i - 1].samples);
        }
    }
    // Over the sweep, the error falls with the tolerance.
    for (size_t s = 0; s < rows.size(); s += tols.size())
        EXPECT_LT(rows[s + tols.size() - 1].error * 3, rows[s].error) << rows[s].tf;
}

class IntegratorSuite : public ::testing::TestWithParam<Integrator> {};

TEST_P(IntegratorSuite, EveryStabilityCaseStaysDefined) {
    std::vector<CheckResult> results;
    for (auto c : stability_suite(true)) {
        c.settings.integrator = GetParam();
        c.settings.tolerance = c.tolerance / 2;
        CheckResult r = check_case_cpu(c);
        r.backend = std::string("cpu-") + integrator_name(GetParam());
        EXPECT_EQ(r.non_finite, 0u) << c.name;
        EXPECT_EQ(r.out_of_range, 0u) << c.name;
        // And within the case's tolerance of its closed form or reference, like the default.
        EXPECT_TRUE(r.passed) << c.name << ": max error " << r.max_error << " > " << c.tolerance;
        results.push_back(r);
    }
    std::printf("%s", check_table(results).c_str());
}

INSTANTIATE_TEST_SUITE_P(All, IntegratorSuite,
                         ::testing::Values(Integrator::Trapezoid, Integrator::Preintegrated, Integrator::Adaptive),
                         [](const ::testing::TestParamInfo<Integrator>& i) { return std::string(integrator_name(i.param)); });
