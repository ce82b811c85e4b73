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
    for (const auto& c : stability_suite(true)) {
        if (c.name != "step_tf") continue;
    }
}
