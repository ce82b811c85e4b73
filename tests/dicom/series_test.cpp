// The phantom written as DICOM (through DCMTK) and read back exactly: values, geometry,
// oblique orientation, reversed slice order, shuffled file names, rescale, enhanced
// multi-frame, every transfer syntax we can write, DICOMDIR, series selection, progress.
#include <algorithm>
#include <cmath>

#include "tests/dicom/dicom_fixtures.h"

using namespace mvr;
using namespace mvr::dicom_test;
namespace mt = mvr::testing;

namespace {

// Loaded (slice axis along +normal) vs written (slice axis along -normal): slice k of the
// phantom is slice N-1-k of the loaded grid. Compares every value and the world position of
// every slice's first voxel and the far corner.
void expect_same_reversed(const Grid& loaded, const Grid& ph, double tol_mm = 1e-6) {
    ASSERT_EQ(loaded.dims, ph.dims);
    const int W = ph.dims[0], H = ph.dims[1], N = ph.dims[2];
    size_t bad = 0;
    for (int k = 0; k < N && bad < 5; ++k)
        for (int j = 0; j < H; ++j)
            for (int i = 0; i < W; ++i) {
                double a = loaded.value(loaded.index(i, j, N - 1 - k));
                double b = ph.value(ph.index(i, j, k));
                if (a != b && bad++ < 5)
                    ADD_FAILURE() << "voxel " << i << "," << j << "," << k << ": " << a
                                  << " != " << b;
            }
    for (int k = 0; k < N; ++k)
        for (Vec3 p : {Vec3{0, 0, 0}, Vec3{double(W - 1), double(H - 1), 0}}) {
            Vec3 wa = loaded.index_to_world.point({p.x, p.y, double(N - 1 - k)});
            Vec3 wb = ph.index_to_world.point({p.x, p.y, double(k)});
            ASSERT_LT(length(wa - wb), tol_mm) << "slice " << k;
        }
}

}  // namespace

TEST(DicomSeries, ObliqueReversedShuffledPhantomReadsBackExactly) {
    Phantom ph = oblique_phantom(40);
    std::string dir = mt::temp_dir("dicom_oblique");
    dicom::SeriesWriteOptions o;
    o.reverse_instance_numbers = true;  // InstanceNumber runs against the slice positions
    o.shuffle_seed = 7;                 // file names in random order
    o.rescale_intercept = -1024;        // stored = HU + 1024
    std::vector<std::string> files = dicom::write_series(ph.ct, dir + "/ct", o);
    ASSERT_EQ(files.size(), static_cast<size_t>(ph.ct.dims[2]));
    // The names really are shuffled: sorting them does not give the slice order.
    std::vector<std::string> sorted = files;
    std::sort(sorted.begin(), sorted.end());
    EXPECT_NE(sorted, files);

    LoadedImage li = load_image(dir + "/ct");
    EXPECT_EQ(li.format, ImageFormat::Dicom);
    const Grid& g = li.grid;
    EXPECT_EQ(g.type, ScalarType::Int16);
    EXPECT_EQ(g.rescale_slope, 1.0);
    EXPECT_EQ(g.rescale_intercept, -1024.0);
    EXPECT_EQ(g.stored(0) - 1024, g.value(0));
    expect_same_reversed(g, ph.ct);
    // Right-handed: the slice axis is row x column (DICOM's normal), spacing kept.
    Vec3 sp = g.spacing();
    EXPECT_NEAR(sp.x, 0.8, 1e-9);
    EXPECT_NEAR(sp.y, 0.9, 1e-9);
    EXPECT_NEAR(sp.z, 1.5, 1e-9);
    EXPECT_TRUE(has_note(li, "DICOM series")) << notes_of(li);
    EXPECT_FALSE(has_note(li, "resampled")) << notes_of(li);

    // The same phantom as NIfTI lands on the same world coordinates.
    save_image(ph.ct, dir + "/ct.nii.gz");
    LoadedImage ni = load_image(dir + "/ct.nii.gz");
    Mat4 to_nifti = inverse(ni.grid.index_to_world);
    size_t checked = 0;
    for (int k = 0; k < g.dims[2]; ++k)
        for (int j = 0; j < g.dims[1]; j += 3)
            for (int i = 0; i < g.dims[0]; i += 3) {
                Vec3 w = g.index_to_world.point({double(i), double(j), double(k)});
                Vec3 q = to_nifti.point(w);
                Vec3 r{std::round(q.x), std::round(q.y), std::round(q.z)};
                ASSERT_LT(length(q - r), 1e-3) << "world " << w.x << "," << w.y << "," << w.z;
                ASSERT_EQ(g.value(g.index(i, j, k)),
                          ni.grid.value(ni.grid.index(int(r.x), int(r.y), int(r.z))));
                ++checked;
            }
    EXPECT_GT(checked, 1000u);
}

TEST(DicomSeries, UnsignedPixelsAreKeptAsInt16WithRescale) {
    Phantom ph = oblique_phantom(32);
    std::string dir = mt::temp_dir("dicom_unsigned");
    dicom::SeriesWriteOptions o;
    o.unsigned_pixels = true;
    o.rescale_intercept = -1024;
    dicom::write_series(ph.ct, dir, o);
    LoadedImage li = load_image(dir);
    EXPECT_EQ(li.grid.type, ScalarType::Int16);
    EXPECT_EQ(li.grid.rescale_intercept, -1024.0);
    expect_same_reversed(li.grid, ph.ct);

    // Stored values above 32767 (slope 0.05): int16 with the intercept moved, values exact.
    std::string dir2 = mt::temp_dir("dicom_unsigned_big");
    o.rescale_slope = 0.05;
    dicom::write_series(ph.ct, dir2, o);
    LoadedImage big = load_image(dir2);
    EXPECT_EQ(big.grid.type, ScalarType::Int16);
    EXPECT_TRUE(has_note(big, "do not fit int16")) << notes_of(big);
    EXPECT_NEAR(big.grid.rescale_intercept, -1024 + 32768 * 0.05, 1e-9);
    const int N = ph.ct.dims[2];
    for (int k = 0; k < N; ++k)
        for (int i = 0; i < ph.ct.dims[0]; ++i) {
            size_t a = big.grid.index(i, 7, N - 1 - k), b = ph.ct.index(i, 7, k);
            ASSERT_NEAR(big.grid.value(a), ph.ct.value(b), 1e-6);
        }
}

TEST(DicomSeries, PerSliceRescaleIsAppliedPerSlice) {
    Grid g = ramp_grid(12, 10, 8);
    std::string dir = mt::temp_dir("dicom_rescale_mix");
    dicom::SeriesWriteOptions o;
    o.series_uid = "1.2.826.0.1.3680043.2.1125.777.1";
    o.rescale_intercept = -1024;
    dicom::write_series(sub_grid(g, 0, 4), dir, o);
    o.rescale_intercept = -2000;  // other slices of the same series: another intercept
    o.file_prefix = "JM";
    o.first_instance = 5;
    dicom::write_series(sub_grid(g, 4, 8), dir, o);
    LoadedImage li = load_image(dir);
    EXPECT_TRUE(has_note(li, "different RescaleSlope/Intercept")) << notes_of(li);
    EXPECT_EQ(li.grid.type, ScalarType::Int16);
    EXPECT_EQ(li.grid.rescale_intercept, 0.0);
    for (size_t v = 0; v < g.voxel_count(); ++v) ASSERT_EQ(li.grid.value(v), g.value(v)) << v;
}

TEST(DicomSeries, EveryWritableTransferSyntaxGivesTheSameVolume) {
    Phantom ph = oblique_phantom(32);
    const char* syntaxes[] = {dicom::ts::kImplicitLittle,
                              dicom::ts::kExplicitLittle,
                              dicom::ts::kExplicitBig,
                              dicom::ts::kDeflated,
                              dicom::ts::kRle,
                              dicom::ts::kJpegLossless,
                              dicom::ts::kJpegLosslessSV1,
                              dicom::ts::kJpegLsLossless,
                              dicom::ts::kJ2kLossless};
    for (const char* ts : syntaxes) {
        for (bool enhanced : {false, true}) {
            SCOPED_TRACE(std::string(ts) + (enhanced ? " enhanced" : " classic"));
            std::string dir = mt::temp_dir("dicom_ts");
            dicom::SeriesWriteOptions o;
            o.transfer_syntax = ts;
            o.enhanced = enhanced;
            o.reverse_instance_numbers = true;
            dicom::write_series(ph.ct, dir, o);
            LoadedImage li = load_image(dir);
            expect_same_reversed(li.grid, ph.ct);
            std::string name;
            for (const auto& t : dicom::transfer_syntaxes())
                if (t.uid == ts) name = t.name;
            EXPECT_TRUE(has_note(li, "transfer syntax " + name)) << notes_of(li);
        }
    }
}

TEST(DicomSeries, EnhancedMultiFrameUsesPerFrameFunctionalGroups) {
    Phantom ph = oblique_phantom(36);
    std::string dir = mt::temp_dir("dicom_enhanced");
    dicom::SeriesWriteOptions o;
    o.enhanced = true;
    o.reverse_instance_numbers = true;  // frames stored in reverse position order
    o.rescale_slope = 0.5;
    o.rescale_intercept = -1000;
    std::vector<std::string> files = dicom::write_series(ph.ct, dir, o);
    ASSERT_EQ(files.size(), 1u);
    // The file alone and its folder give the same volume.
    for (const std::string& p : {files[0], dir}) {
        LoadedImage li = load_image(p);
        EXPECT_TRUE(has_note(li, "per-frame functional groups")) << notes_of(li);
        EXPECT_EQ(li.grid.rescale_slope, 0.5);
        EXPECT_EQ(li.grid.rescale_intercept, -1000.0);
        expect_same_reversed(li.grid, ph.ct);
    }
}

TEST(DicomSeries, DicomdirWrittenByDcmtkFindsTheSeries) {
    Phantom ph = oblique_phantom(32);
    std::string dir = mt::temp_dir("dicom_dicomdir");
    dicom::SeriesWriteOptions o;
    o.write_dicomdir = true;
    o.shuffle_seed = 3;
    dicom::write_series(ph.ct, dir, o);
    ASSERT_TRUE(fs::exists(dir + "/DICOMDIR"));
    EXPECT_EQ(format_from_path(dir + "/DICOMDIR"), ImageFormat::Dicom);
    LoadedImage li = load_image(dir + "/DICOMDIR");
    EXPECT_TRUE(has_note(li, "through the DICOMDIR")) << notes_of(li);
    expect_same_reversed(li.grid, ph.ct);
}

TEST(DicomSeries, SeveralSeriesTheLargestCtIsChosenAndAnyCanBeSelected) {
    std::string dir = mt::temp_dir("dicom_two_series");
    Grid big = ramp_grid(10, 8, 12), small = ramp_grid(6, 5, 4, {1, 1, 3});
    dicom::SeriesWriteOptions a;
    a.series_uid = "1.2.826.0.1.3680043.2.1125.100.1";
    a.series_description = "big";
    dicom::write_series(big, dir + "/a", a);
    dicom::SeriesWriteOptions b;
    b.series_uid = "1.2.826.0.1.3680043.2.1125.100.2";
    b.series_description = "small";
    b.file_prefix = "XX";
    dicom::write_series(small, dir + "/b", b);
    dicom::SeriesWriteOptions c = b;  // an MR series with even more slices: not the default
    c.series_uid = "1.2.826.0.1.3680043.2.1125.100.3";
    c.modality = "MR";
    c.file_prefix = "MR";
    dicom::write_series(ramp_grid(6, 5, 20), dir + "/c", c);

    LoadedImage li = load_image(dir);
    EXPECT_EQ(li.grid.dims, big.dims);
    EXPECT_TRUE(has_note(li, "the CT series with the most slices")) << notes_of(li);
    EXPECT_TRUE(has_note(li, "holds 3 series")) << notes_of(li);
    EXPECT_TRUE(has_note(li, "#series=UID")) << notes_of(li);

    LoadedImage s = load_image(dir + "#series=" + b.series_uid);
    EXPECT_EQ(s.grid.dims, small.dims);
    for (size_t v = 0; v < small.voxel_count(); ++v) ASSERT_EQ(s.grid.value(v), small.value(v));
    LoadOptions lo;
    lo.dicom_series = c.series_uid;
    EXPECT_EQ(load_image(dir, lo).grid.dims[2], 20);
    std::string err = error_of(dir + "#series=1.2.3.4");
    EXPECT_CONTAINS(err, "no series with SeriesInstanceUID 1.2.3.4");
    EXPECT_CONTAINS(err, b.series_uid);

    std::string info = dicom::describe(dir);
    for (const auto* uid : {&a.series_uid, &b.series_uid, &c.series_uid})
        EXPECT_CONTAINS(info, *uid);
    EXPECT_CONTAINS(info, "dims 10 x 8 x 12");
    EXPECT_CONTAINS(info, "\"small\"");
    EXPECT_CONTAINS(info, "MR #1");
}

TEST(DicomSeries, ProgressIsReportedWhileLoadingHundredsOfSlices) {
    Grid g = ramp_grid(16, 16, 300, {0.5, 0.5, 0.5});
    std::string dir = mt::temp_dir("dicom_progress");
    dicom::write_series(g, dir);
    std::vector<double> seen;
    LoadOptions lo;
    lo.progress = [&](double f) { seen.push_back(f); };
    LoadedImage li = load_image(dir, lo);
    EXPECT_EQ(li.grid.dims[2], 300);
    ASSERT_GT(seen.size(), 50u);
    for (size_t i = 1; i < seen.size(); ++i) ASSERT_GE(seen[i], seen[i - 1] - 1e-12) << i;
    EXPECT_EQ(seen.back(), 1.0);
    EXPECT_LT(seen.front(), 0.1);
}

TEST(DicomSeries, FormatDetection) {
    Grid g = ramp_grid(4, 4, 2);
    std::string dir = mt::temp_dir("dicom_detect");
    std::vector<std::string> files = dicom::write_series(g, dir + "/dcm");
    EXPECT_EQ(format_from_path(dir + "/dcm"), ImageFormat::Dicom);
    EXPECT_EQ(format_from_path(files[0]), ImageFormat::Dicom);  // no extension: DICM marker
    EXPECT_EQ(format_from_path(dir + "/dcm#series=1.2.3"), ImageFormat::Dicom);
    EXPECT_EQ(format_from_path(dir + "/missing.dcm"), ImageFormat::Unknown);
    // A PNG slice folder stays an image stack.
    SaveOptions so;
    so.stack_offset = 1000;
    save_image(g, dir + "/png", so);
    EXPECT_EQ(format_from_path(dir + "/png"), ImageFormat::Stack);
    EXPECT_EQ(load_image(dir + "/png").format, ImageFormat::Stack);
}
