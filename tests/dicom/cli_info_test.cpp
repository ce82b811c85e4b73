// `mvr info` on DICOM: the series list, what could not be read, SEG segments (the binary is
// built next to the tests; the test is skipped when it was not built).
#include <sys/wait.h>

#include <cstdio>
#include <memory>

#include "tests/dicom/dicom_fixtures.h"
#include "ui/scene/scene.h"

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

namespace {

// "spacing A x B x C mm" after `key` in `out`: the three numbers.
std::array<double, 3> spacing_after(const std::string& out, const std::string& key) {
    size_t p = out.find(key);
    std::array<double, 3> s{-1, -1, -1};
    if (p == std::string::npos) return s;
    std::sscanf(out.c_str() + p + key.size(), "%lf x %lf x %lf", &s[0], &s[1], &s[2]);
    return s;
}

}  // namespace

TEST(DicomCli, InfoSummaryAndGeometryGiveOneSliceSpacing) {
    if (!fs::exists(std::string(MVR_BINARY_DIR) + "/mvr")) GTEST_SKIP() << "mvr not built";
    // An oblique series: the summary's slice spacing is the geometry's.
    Phantom ph = oblique_phantom(40);
    std::string dir = mt::temp_dir("dicom_info_oblique");
    dicom::write_series(ph.ct, dir + "/ct", {});
    int code = 0;
    std::string out = run_mvr("info " + dir + "/ct", &code);
    ASSERT_EQ(code, 0) << out;
    auto summary = spacing_after(out, "; spacing ");
    auto geometry = spacing_after(out, "\nspacing: ");
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(summary[a], geometry[a], 5e-6 * geometry[a]) << a << "\n" << out;
    // A missing slice (the loader fills it): the summary gave the median gap or the span over
    // the gaps; both now give the loader's spacing.
    for (int missing : {1, 2}) {
        std::string d2 = mt::temp_dir("dicom_info_missing");
        std::vector<std::string> files = dicom::write_series(ramp_grid(8, 6, 9), d2, {});
        fs::remove(files[3]);
        if (missing == 2) fs::remove(files[6]);
        out = run_mvr("info " + d2, &code);
        ASSERT_EQ(code, 0) << out;
        summary = spacing_after(out, "; spacing ");
        geometry = spacing_after(out, "\nspacing: ");
        EXPECT_NEAR(summary[2], geometry[2], 1e-9) << out;
        EXPECT_NEAR(geometry[2], 2.0, 1e-9) << out;
    }
    // A single slice: the spacing the loader takes, never 0.
    if (!have_pydicom("CT_small.dcm")) return;
    out = run_mvr("info " + pydicom("CT_small.dcm"), &code);
    ASSERT_EQ(code, 0) << out;
    EXPECT_CONTAINS(out, "spacing 0.661468 x 0.661468 x 5 mm (one slice: SpacingBetweenSlices)");
    EXPECT_CONTAINS(out, "\nspacing: 0.661468 x 0.661468 x 5 mm");
}

TEST(DicomCli, InfoReportsATruncatedFileOnceAndNoRescaledLabels) {
    if (!fs::exists(std::string(MVR_BINARY_DIR) + "/mvr")) GTEST_SKIP() << "mvr not built";
    int code = 0;
    if (have_pydicom("MR_truncated.dcm")) {
        std::string out = run_mvr("info " + pydicom("MR_truncated.dcm"), &code);  // stdout + stderr
        EXPECT_NE(code, 0);
        size_t n = 0;
        for (size_t p = out.find("truncated DICOM file"); p != std::string::npos;
             p = out.find("truncated DICOM file", p + 1))
            ++n;
        EXPECT_EQ(n, 1u) << out;
    }
    // Enhanced CT with a rescale: a few distinct stored values, but they are intensities.
    Grid g = ramp_grid(6, 5, 4);
    for (size_t v = 0; v < g.voxel_count(); ++v) g.set_stored(v, 100 + 10 * (v % 3));
    std::string dir = mt::temp_dir("dicom_info_enhanced");
    dicom::SeriesWriteOptions o;
    o.enhanced = true;
    o.rescale_slope = 0.5;
    o.rescale_intercept = -1000;
    dicom::write_series(g, dir, o);
    std::string out = run_mvr("info " + dir, &code);
    ASSERT_EQ(code, 0) << out;
    EXPECT_CONTAINS(out, "labels: none (the values are rescaled intensities, not a label map)");
    EXPECT_EQ(out.find("labels (3 values)"), std::string::npos) << out;
}

TEST(DicomCli, SceneConfigSelectsASeries) {
    // docs/dicom.md: "ct": "dir#series=UID" in a scene config picks that series.
    std::string dir = mt::temp_dir("dicom_scene_series");
    dicom::SeriesWriteOptions a, b;
    a.series_uid = "1.2.826.0.1.3680043.2.1125.1";
    b.series_uid = "1.2.826.0.1.3680043.2.1125.2";
    dicom::write_series(ramp_grid(6, 5, 4), dir + "/ct/a", a);
    dicom::write_series(ramp_grid(7, 5, 9), dir + "/ct/b", b);
    for (const auto& [uid, slices] : {std::pair<std::string, int>{a.series_uid, 4}, {b.series_uid, 9}}) {
        mt::write_text(dir + "/s.json", "{\"data\": {\"ct\": \"ct#series=" + uid + "\"}, \"render\": {\"size\": [8, 8]}}");
        Scene s = build_scene(parse_scene(dir + "/s.json"));
        ASSERT_TRUE(s.ct);
        EXPECT_EQ(s.ct->dims[2], slices) << uid;
    }
}
