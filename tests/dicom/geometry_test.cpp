// Series whose slices do not form a clean grid: missing slices, uneven spacing, duplicate
// positions, gantry tilt, odd slices out (size, orientation, no pixel data). Each is detected,
// said in the notes, and resampled or refused as docs/dicom.md describes.
#include <algorithm>
#include <cmath>

#include "tests/dicom/dicom_fixtures.h"

using namespace mvr;
using namespace mvr::dicom_test;
namespace mt = mvr::testing;

namespace {

const char* kUid = "1.2.826.0.1.3680043.2.1125.4242.1";

dicom::SeriesWriteOptions opts(const std::string& prefix = "IM", int first = 1) {
    dicom::SeriesWriteOptions o;
    o.series_uid = kUid;
    o.file_prefix = prefix;
    o.first_instance = first;
    return o;
}

double slice_mean(const Grid& g, int k) {
    double s = 0;
    for (int j = 0; j < g.dims[1]; ++j)
        for (int i = 0; i < g.dims[0]; ++i) s += g.value(g.index(i, j, k));
    return s / (g.dims[0] * g.dims[1]);
}

}  // namespace

TEST(DicomGeometry, OneMissingSliceIsFilledByInterpolation) {
    Grid g = ramp_grid(12, 10, 20);
    std::string dir = mt::temp_dir("dicom_missing1");
    std::vector<std::string> files = dicom::write_series(g, dir, opts());
    fs::remove(files[9]);
    LoadedImage li = load_image(dir);
    EXPECT_TRUE(has_note(li, "missing slices: 1 slice(s)")) << notes_of(li);
    EXPECT_TRUE(has_note(li, "filled by linear interpolation")) << notes_of(li);
    ASSERT_EQ(li.grid.dims, g.dims);
    EXPECT_NEAR(li.grid.spacing().z, 2.0, 1e-9);
    for (int k = 0; k < 20; ++k) {
        if (k == 9) continue;
        for (int i = 0; i < 12; ++i)
            ASSERT_EQ(li.grid.value(li.grid.index(i, 3, k)), g.value(g.index(i, 3, k))) << k;
    }
    // The filled slice is the mean of its neighbours (rounded to the stored integers).
    for (int i = 0; i < 12; ++i) {
        double want = 0.5 * (g.value(g.index(i, 3, 8)) + g.value(g.index(i, 3, 10)));
        EXPECT_NEAR(li.grid.value(li.grid.index(i, 3, 9)), want, 0.5);
    }
}

TEST(DicomGeometry, IsolatedMissingSlicesAreAllFilled) {
    Grid g = ramp_grid(8, 8, 20);
    std::string dir = mt::temp_dir("dicom_missing_isolated");
    std::vector<std::string> files = dicom::write_series(g, dir, opts());
    for (int k : {3, 5, 7, 9, 11}) fs::remove(files[k]);
    LoadedImage li = load_image(dir);
    EXPECT_TRUE(has_note(li, "missing slices: 5 slice(s)")) << notes_of(li);
    ASSERT_EQ(li.grid.dims[2], 20);
    for (int k : {0, 4, 12, 19})
        ASSERT_EQ(li.grid.value(li.grid.index(2, 2, k)), g.value(g.index(2, 2, k)));
}

TEST(DicomGeometry, AGapOfManySlicesIsRefusedAndTheLongestRunIsLoaded) {
    Grid g = ramp_grid(8, 8, 20);
    std::string dir = mt::temp_dir("dicom_missing_block");
    std::vector<std::string> files = dicom::write_series(g, dir, opts());
    for (int k = 3; k <= 8; ++k) fs::remove(files[k]);  // 6 slices in a row
    LoadedImage li = load_image(dir);
    EXPECT_TRUE(has_note(li, "refused to resample: 6 slices missing")) << notes_of(li);
    EXPECT_TRUE(has_note(li, "longest evenly spaced run (11 of 14 slices)")) << notes_of(li);
    ASSERT_EQ(li.grid.dims[2], 11);  // slices 9..19
    for (int k = 0; k < 11; ++k)
        ASSERT_EQ(li.grid.value(li.grid.index(2, 2, k)), g.value(g.index(2, 2, 9 + k)));
    Vec3 o = g.index_to_world.point({0, 0, 9});
    EXPECT_LT(length(li.grid.origin() - o), 1e-6);
    EXPECT_NEAR(li.grid.spacing().z, 2.0, 1e-9);
}

TEST(DicomGeometry, UnevenSpacingIsResampledToTheSmallestGap) {
    // Slices 0..9 at 1 mm, then 5 more at 1.5 mm (10.5 .. 16.5): one series.
    Grid fine = ramp_grid(8, 6, 10, {1, 1, 1}, {0, 0, 0});
    Grid coarse = ramp_grid(8, 6, 5, {1, 1, 1.5}, {0, 0, 10.5});
    std::string dir = mt::temp_dir("dicom_uneven");
    dicom::write_series(fine, dir, opts("AA", 1));
    dicom::write_series(coarse, dir, opts("BB", 11));
    LoadedImage li = load_image(dir);
    EXPECT_TRUE(has_note(li, "non-uniform slice spacing (gaps from 1 to 1.5 mm)")) << notes_of(li);
    // 16.5 mm in steps as close to 1 mm as fit: 17 steps of 16.5 / 17 mm.
    EXPECT_TRUE(has_note(li, "resampled to a uniform 0.970588 mm")) << notes_of(li);
    ASSERT_EQ(li.grid.dims[2], 18);
    EXPECT_NEAR(li.grid.spacing().z, 16.5 / 17, 1e-9);
    // The end slices are original; one in between is the linear mix of its neighbours.
    EXPECT_EQ(slice_mean(li.grid, 0), slice_mean(fine, 0));
    EXPECT_EQ(slice_mean(li.grid, 17), slice_mean(coarse, 4));
    double t = 5 * 16.5 / 17;  // between fine slices 4 and 5
    double w = t - 4;
    EXPECT_NEAR(slice_mean(li.grid, 5), (1 - w) * slice_mean(fine, 4) + w * slice_mean(fine, 5),
                0.5);
}

TEST(DicomGeometry, DuplicatePositionsAreLeftOut) {
    Grid g = ramp_grid(8, 8, 6);
    Grid other = g;  // same positions, other values: a second acquisition
    other.data = std::make_shared<std::vector<uint8_t>>(*g.data);
    for (size_t v = 0; v < other.voxel_count(); ++v) other.set_stored(v, 5);
    std::string dir = mt::temp_dir("dicom_dups");
    dicom::write_series(g, dir, opts("AA", 1));
    dicom::write_series(other, dir, opts("BB", 101));  // higher InstanceNumbers
    LoadedImage li = load_image(dir);
    EXPECT_TRUE(has_note(li, "6 frame(s) at a position another frame already has")) << notes_of(li);
    ASSERT_EQ(li.grid.dims, g.dims);
    for (size_t v = 0; v < g.voxel_count(); ++v) ASSERT_EQ(li.grid.value(v), g.value(v));
}

TEST(DicomGeometry, GantryTiltIsDetectedAndSlicesShiftedOntoAnOrthogonalGrid) {
    // Slice positions move one pixel along x per slice: a sheared stack (tilt atan(0.5/2)).
    Grid g = ramp_grid(16, 10, 6, {0.5, 0.5, 2.0}, {0, 0, 0});
    g.index_to_world(0, 2) = 0.5;
    std::string dir = mt::temp_dir("dicom_tilt");
    dicom::write_series(g, dir, opts());
    LoadedImage li = load_image(dir);
    EXPECT_TRUE(has_note(li, "gantry tilt")) << notes_of(li);
    EXPECT_TRUE(has_note(li, "(14.0362 degrees)")) << notes_of(li);  // atan(0.5 / 2)
    const Grid& o = li.grid;
    ASSERT_EQ(o.dims, g.dims);
    // Orthogonal now: the slice axis is the normal.
    EXPECT_NEAR(o.index_to_world(0, 2), 0.0, 1e-12);
    EXPECT_NEAR(o.index_to_world(2, 2), 2.0, 1e-9);
    double lowest = 1e9;
    for (size_t v = 0; v < g.voxel_count(); ++v) lowest = std::min(lowest, g.value(v));
    for (int k = 0; k < 6; ++k)
        for (int i = 0; i < 16; ++i) {
            // Output voxel (i, 4, k) lies where input slice k has pixel i - k.
            double want = i - k >= 0 ? g.value(g.index(i - k, 4, k)) : lowest;
            ASSERT_EQ(o.value(o.index(i, 4, k)), want) << i << "," << k;
        }
}

TEST(DicomGeometry, OddSlicesOutAreLeftOutWithANote) {
    Grid g = ramp_grid(10, 8, 8);
    std::string dir = mt::temp_dir("dicom_odd");
    std::vector<std::string> files = dicom::write_series(g, dir, opts());
    // A slice of another size, a localizer in another orientation, one without pixel data.
    Grid wrong_size = sub_grid(ramp_grid(12, 8, 9), 8, 9);
    dicom::write_series(wrong_size, dir, opts("SZ", 50));
    Grid localizer = ramp_grid(10, 8, 1);
    localizer.set_geometry({0, 0, 0}, {1, 1, 1}, {1, 0, 0, 0, 0, 1, 0, -1, 0});
    dicom::write_series(localizer, dir, opts("LO", 60));
    std::vector<std::string> nopix = dicom::write_series(sub_grid(g, 3, 4), dir, opts("NP", 70));
    ASSERT_TRUE(strip_pixel_data(nopix[0]));
    LoadedImage li = load_image(dir);
    std::string n = notes_of(li);
    EXPECT_CONTAINS(n, "different image size");
    EXPECT_CONTAINS(n, "SZ000050");
    EXPECT_CONTAINS(n, "different orientation");
    EXPECT_CONTAINS(n, "LO000060");
    EXPECT_CONTAINS(n, "NP000070: no pixel data");
    ASSERT_EQ(li.grid.dims, g.dims);
    for (size_t v = 0; v < g.voxel_count(); ++v) ASSERT_EQ(li.grid.value(v), g.value(v));
    std::string info = dicom::describe(dir);
    EXPECT_CONTAINS(info, "no pixel data");
}

TEST(DicomGeometry, SingleSliceUsesTheSliceThickness) {
    Grid g = ramp_grid(9, 7, 1, {0.4, 0.4, 3.0});
    std::string dir = mt::temp_dir("dicom_single");
    std::vector<std::string> files = dicom::write_series(g, dir);
    LoadedImage li = load_image(files[0]);
    EXPECT_EQ(li.grid.dims, g.dims);
    EXPECT_NEAR(li.grid.spacing().z, 3.0, 1e-9);
    EXPECT_TRUE(has_note(li, "single slice")) << notes_of(li);
}
