// `mvr info` on DICOM: the series list, what could not be read, SEG segments (the binary is
// built next to the tests; the test is skipped when it was not built).
#include <sys/wait.h>

#include <cstdio>
#include <memory>

#include "tests/dicom/dicom_fixtures.h"

using namespace mvr;
using namespace mvr::dicom_test;
namespace mt = mvr::testing;

namespace {

std::string run_mvr(const std::string& args, int* code) {
    std::string cmd = std::string(MVR_BINARY_DIR) + "/mvr " + args + " 2>&1";
    std::unique_ptr<FILE, int (*)(FILE*)> p(popen(cmd.c_str(), "r"), pclose);
    std::string out;
    char buf[4096];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, p.get())) > 0) out.append(buf, n);
    int status = pclose(p.release());
    *code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return out;
}

}  // namespace

TEST(DicomCli, InfoListsSeriesProblemsAndSegments) {
    if (!fs::exists(std::string(MVR_BINARY_DIR) + "/mvr")) GTEST_SKIP() << "mvr not built";
    if (!have_pydicom("dicomdirtests/DICOMDIR") || !have_pydicom("liver_1frame.dcm")) return;
    int code = 0;
    std::string out = run_mvr("info " + pydicom("dicomdirtests"), &code);
    EXPECT_EQ(code, 0) << out;
    EXPECT_CONTAINS(out, "series (13)");
    EXPECT_CONTAINS(out, "CT #5, CTImageStorage, \"SmartScore - Gated 0.5 sec\"");
    EXPECT_CONTAINS(out, "no pixel data (50 files)");  // TINY_ALPHA
    EXPECT_CONTAINS(out, "dims: 16 x 16 x 5");         // then the loaded default series
    EXPECT_CONTAINS(out, "note: folder holds 13 series");

    out = run_mvr("info " + pydicom("liver_1frame.dcm"), &code);
    EXPECT_EQ(code, 0) << out;
    EXPECT_CONTAINS(out, "segments (1)");
    EXPECT_CONTAINS(out, "Liver");
    EXPECT_CONTAINS(out, "221 130 101");

    out = run_mvr("info " + pydicom("rtplan.dcm"), &code);
    EXPECT_NE(code, 0);
    EXPECT_CONTAINS(out, "not an image (RTPlanStorage");
}
