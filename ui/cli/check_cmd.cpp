// mvr check: the stability suite on the CPU backend (and with --gl the GLSL backend) as a
// table; exits non-zero when a case fails.
#include <cstdio>
#include <string>

#include "plugin/base/error.h"
#include "ui/scene/convergence.h"
#include "ui/scene/stability.h"

namespace mvr {

bool check_cases_gl(const std::vector<StabilityCase>& cases, std::vector<CheckResult>& out,
                    std::string* why);  // check_gl.cpp

int cmd_check(int argc, char** argv) {
    bool quick = false, gl = false, convergence = true;
    std::string only;
    for (int i = 2; i < argc; ++i) {
        std::string a = argv[i];
        if (a == "--quick")
            quick = true;
        else if (a == "--case" && i + 1 < argc)
            only = argv[++i], convergence = false;
        else if (a == "--no-convergence")
            convergence = false;
        else if (a == "--gl")
            gl = true;  // also every case on the GLSL backend (all pass: tests/stability)
        else
            fail("unknown option " + a + " for mvr check (--quick, --case NAME, --gl, --no-convergence)");
    }
    std::vector<StabilityCase> cases;
    for (auto& c : stability_suite(quick))
        if (only.empty() || c.name == only) cases.push_back(std::move(c));
    if (cases.empty()) fail("no stability case is called \"" + only + "\"");
    std::vector<CheckResult> results;
    for (const auto& c : cases) results.push_back(check_case_cpu(c));
    std::string why;
    if (gl && !check_cases_gl(cases, results, &why))
        std::fprintf(stderr, "mvr check: GL backend not checked: %s\n", why.c_str());
    std::string t = check_table(results);
    std::fputs(t.c_str(), stdout);
    int rc = 0;
    for (const auto& r : results)
        if (!r.passed) rc = 1;
    if (convergence) {
        // The error against the step (CPU): observed orders against what each rule promises.
        auto curves = measure_convergence();
        std::printf("\nconvergence (max abs error against the reference, CPU backend):\n%s",
                    convergence_table(curves).c_str());
        for (const auto& c : curves)
            if (!c.passed) rc = 1;
    }
    return rc;
}

}  // namespace mvr
