// Real DICOM files from Debian's python3-pydicom (2.3.1). The expected values were read
// independently with the system python's pydicom and numpy, e.g.
//   /usr/bin/python3 -c "import pydicom; d = pydicom.dcmread(f); a = d.pixel_array;
//                        print(a.shape, a.sum(), a[10, 20], d.ImagePositionPatient, ...)"
// and are hard-coded here (pixel_array is indexed [row, column] = [j, i]).
#include <algorithm>
#include <cmath>

#include "tests/dicom/dicom_fixtures.h"

using namespace mvr;
using namespace mvr::dicom_test;
namespace mt = mvr::testing;

namespace {

double stored_sum(const Grid& g) {
    double s = 0;
    for (size_t v = 0; v < g.voxel_count(); ++v) s += g.stored(v);
    return s;
}

void expect_mr_small(const Grid& g, const std::string& what) {
    SCOPED_TRACE(what);
    // pydicom: shape (64, 64), sum 2125338, a[0,0] 905, a[10,20] 316, a[63,63] 862,
    // a[31,40] 1339, min 127, max 2145; IPP [-83.9063, -91.2, 6.6406], IOP [1,0,0,0,1,0],
    // PixelSpacing [0.3125, 0.3125], SliceThickness 0.8, no rescale.
    ASSERT_EQ(g.dims, (std::array<int, 3>{64, 64, 1}));
    EXPECT_EQ(g.type, ScalarType::Int16);
    EXPECT_EQ(stored_sum(g), 2125338.0);
    EXPECT_EQ(g.stored(g.index(0, 0, 0)), 905);
    EXPECT_EQ(g.stored(g.index(20, 10, 0)), 316);
    EXPECT_EQ(g.stored(g.index(63, 63, 0)), 862);
    EXPECT_EQ(g.stored(g.index(40, 31, 0)), 1339);
    EXPECT_EQ(g.rescale_slope, 1.0);
    EXPECT_EQ(g.rescale_intercept, 0.0);
    Vec3 o = g.origin();
    EXPECT_NEAR(o.x, -83.9063, 1e-9);
    EXPECT_NEAR(o.y, -91.2, 1e-9);
    EXPECT_NEAR(o.z, 6.6406, 1e-9);
    EXPECT_NEAR(g.index_to_world(0, 0), 0.3125, 1e-12);
    EXPECT_NEAR(g.index_to_world(1, 1), 0.3125, 1e-12);
    EXPECT_NEAR(g.index_to_world(2, 2), 0.8, 1e-12);
}

}  // namespace

TEST(DicomRealFiles, MrSmallInEveryTransferSyntaxGivesTheSamePixels) {
    if (!have_pydicom("MR_small.dcm")) return;
    LoadedImage ref = load_image(pydicom("MR_small.dcm"));
    expect_mr_small(ref.grid, "MR_small.dcm");
    // pydicom's copies of the same image: implicit VR, two explicit big endian files (dcmodify
    // and dcmconv), RLE, JPEG-LS lossless, JPEG 2000 lossless (openjp2), and a copy with
    // excess padding after the pixel data.
    const char* files[] = {
        "MR_small_implicit.dcm", "MR_small_bigendian.dcm",        "MR_small_expb.dcm",
        "MR_small_RLE.dcm",      "MR_small_jpeg_ls_lossless.dcm", "MR_small_jp2klossless.dcm",
        "MR_small_padded.dcm"};
    for (const char* f : files) {
        if (!have_pydicom(f)) continue;
        LoadedImage li = load_image(pydicom(f));
        expect_mr_small(li.grid, f);
        ASSERT_EQ(*li.grid.data, *ref.grid.data) << f;
    }
    // Syntaxes pydicom ships no MR_small for: re-encoded here with DCMTK's encoders.
    std::string dir = mt::temp_dir("dicom_mr_syntaxes");
    for (const char* ts : {dicom::ts::kDeflated, dicom::ts::kJpegLossless,
                           dicom::ts::kJpegLosslessSV1, dicom::ts::kRle, dicom::ts::kJ2kLossless}) {
        std::string out = dir + "/mr_" + std::string(ts) + ".dcm";
        dicom::convert_file(pydicom("MR_small.dcm"), out, ts);
        LoadedImage li = load_image(out);
        expect_mr_small(li.grid, std::string("converted to ") + ts);
        ASSERT_EQ(*li.grid.data, *ref.grid.data) << ts;
    }
}

TEST(DicomRealFiles, CtSmallHasRescaleAndGeometry) {
    if (!have_pydicom("CT_small.dcm")) return;
    LoadedImage li = load_image(pydicom("CT_small.dcm"));
    const Grid& g = li.grid;
    // pydicom: (128, 128), sum 14826310, a[0,0] 175, a[64,64] 1928, a[100,30] 1089,
    // RescaleSlope 1, RescaleIntercept -1024, IPP [-158.135803, -179.035797, -75.699997],
    // PixelSpacing [0.661468, 0.661468], SpacingBetweenSlices 5.
    ASSERT_EQ(g.dims, (std::array<int, 3>{128, 128, 1}));
    EXPECT_EQ(g.type, ScalarType::Int16);
    EXPECT_EQ(stored_sum(g), 14826310.0);
    EXPECT_EQ(g.stored(g.index(0, 0, 0)), 175);
    EXPECT_EQ(g.stored(g.index(64, 64, 0)), 1928);
    EXPECT_EQ(g.stored(g.index(30, 100, 0)), 1089);
    EXPECT_EQ(g.value(g.index(64, 64, 0)), 1928 - 1024);
    EXPECT_EQ(g.rescale_intercept, -1024.0);
    Vec3 o = g.origin();
    EXPECT_NEAR(o.x, -158.135803, 1e-9);
    EXPECT_NEAR(o.y, -179.035797, 1e-9);
    EXPECT_NEAR(o.z, -75.699997, 1e-9);
    EXPECT_NEAR(g.spacing().x, 0.661468, 1e-12);
    EXPECT_NEAR(g.spacing().z, 5.0, 1e-12);
}

TEST(DicomRealFiles, RtDoseMultiFrameInThreeSyntaxes) {
    // pydicom: (15, 10, 10) uint32, sum 1519910000, a[0,0,0] 1249000, a[7,3,5] 1073000,
    // a[14,9,9] 799000; IPP [189.43125, 199.43125, -761.87], GridFrameOffsetVector 0, 5, ...
    // 70; DoseGridScaling 1e-6. The same values in implicit LE, explicit BE and RLE.
    for (const char* f : {"rtdose.dcm", "rtdose_expb.dcm", "rtdose_rle.dcm"}) {
        if (!have_pydicom(f)) continue;
        SCOPED_TRACE(f);
        LoadedImage li = load_image(pydicom(f));
        const Grid& g = li.grid;
        ASSERT_EQ(g.dims, (std::array<int, 3>{10, 10, 15}));
        EXPECT_EQ(g.type, ScalarType::UInt32);
        EXPECT_EQ(stored_sum(g), 1519910000.0);
        EXPECT_EQ(g.stored(g.index(0, 0, 0)), 1249000);
        EXPECT_EQ(g.stored(g.index(5, 3, 7)), 1073000);
        EXPECT_EQ(g.stored(g.index(9, 9, 14)), 799000);
        EXPECT_NEAR(g.rescale_slope, 1e-6, 1e-18);
        EXPECT_TRUE(has_note(li, "DoseGridScaling")) << notes_of(li);
        Vec3 o = g.origin();
        EXPECT_NEAR(o.x, 189.43125, 1e-9);
        EXPECT_NEAR(o.y, 199.43125, 1e-9);
        EXPECT_NEAR(o.z, -761.87, 1e-9);
        EXPECT_NEAR(g.spacing().z, 5.0, 1e-9);
    }
}

TEST(DicomRealFiles, DeflatedFile) {
    if (!have_pydicom("image_dfl.dcm")) return;
    // pydicom: (512, 512) uint8, sum 33322688, a[0,0] 213, a[256,256] 65, a[100,400] 70.
    LoadedImage li = load_image(pydicom("image_dfl.dcm"));
    const Grid& g = li.grid;
    ASSERT_EQ(g.dims, (std::array<int, 3>{512, 512, 1}));
    EXPECT_EQ(g.type, ScalarType::UInt8);
    EXPECT_EQ(stored_sum(g), 33322688.0);
    EXPECT_EQ(g.stored(g.index(0, 0, 0)), 213);
    EXPECT_EQ(g.stored(g.index(256, 256, 0)), 65);
    EXPECT_EQ(g.stored(g.index(400, 100, 0)), 70);
    EXPECT_TRUE(has_note(li, "Deflated Explicit VR Little Endian")) << notes_of(li);
}

TEST(DicomRealFiles, LossyJpegAgreesWithLossyJpeg2000OfTheSameImage) {
    // JPGExtended.dcm (12-bit lossy JPEG, DCMTK's dcmjpeg) and JPEG2000.dcm (lossy J2K,
    // openjp2) are both made from the NEMA image NM1 (pydicom's README): two independent
    // decoders must agree up to the compression error. Both 256 x 1024.
    if (!have_pydicom("JPGExtended.dcm") || !have_pydicom("JPEG2000.dcm")) return;
    LoadedImage jpg = load_image(pydicom("JPGExtended.dcm"));
    LoadedImage j2k = load_image(pydicom("JPEG2000.dcm"));
    ASSERT_EQ(jpg.grid.dims, (std::array<int, 3>{256, 1024, 1}));
    ASSERT_EQ(j2k.grid.dims, jpg.grid.dims);
    double diff = 0, range_lo = 1e9, range_hi = -1e9;
    for (size_t v = 0; v < jpg.grid.voxel_count(); ++v) {
        diff += std::fabs(jpg.grid.value(v) - j2k.grid.value(v));
        range_lo = std::min(range_lo, jpg.grid.value(v));
        range_hi = std::max(range_hi, jpg.grid.value(v));
    }
    diff /= jpg.grid.voxel_count();
    EXPECT_LT(diff, 6.0);  // measured 4.25 on values 0 .. 264
    EXPECT_GT(range_hi, 200.0);
    // JPEG-lossy.dcm is the same JPEG with broken SOS parameters; DCMTK decodes it the same.
    if (have_pydicom("JPEG-lossy.dcm")) {
        EXPECT_EQ(*load_image(pydicom("JPEG-lossy.dcm")).grid.data, *jpg.grid.data);
    }
}

TEST(DicomRealFiles, Jpeg2000SignAndPrecisionMismatches) {
    // J2K_pixelrep_mismatch.dcm: an unsigned 13-bit J2K stream in a signed (PixelRepresentation
    // 1, BitsStored 13) CT without rescale. Read as the header says, the padding is -2000
    // (read as unsigned it would be 6192) and the centre (256, 256) is soft tissue.
    if (have_pydicom("J2K_pixelrep_mismatch.dcm")) {
        LoadedImage li = load_image(pydicom("J2K_pixelrep_mismatch.dcm"));
        ASSERT_EQ(li.grid.dims, (std::array<int, 3>{512, 512, 1}));
        EXPECT_EQ(li.grid.value(li.grid.index(10, 10, 0)), -2000);
        double lo, hi;
        li.grid.value_range(&lo, &hi);
        EXPECT_EQ(lo, -2000);
        double c = li.grid.value(li.grid.index(256, 256, 0));
        EXPECT_GT(c, -100);
        EXPECT_LT(c, 200);
    }
    // 693_J2KI.dcm: a lossy signed 16-bit J2K stream, BitsStored 14, PixelPaddingValue -2000,
    // RescaleIntercept -1024 (pydicom). The corner is padding up to the lossy error.
    if (have_pydicom("693_J2KI.dcm")) {
        LoadedImage li = load_image(pydicom("693_J2KI.dcm"));
        EXPECT_NEAR(li.grid.stored(li.grid.index(10, 10, 0)), -2000, 50);
        EXPECT_EQ(li.grid.rescale_intercept, -1024.0);
        double c = li.grid.value(li.grid.index(256, 256, 0));  // head CT: brain, 0..80 HU
        EXPECT_GT(c, -50);
        EXPECT_LT(c, 120);
    }
}

TEST(DicomRealFiles, DicomdirOfSmallCtSeries) {
    const std::string dd = "dicomdirtests/DICOMDIR";
    if (!have_pydicom(dd)) return;
    // dcmgpdir-made DICOMDIR with 13 series (pydicom README). The default is the CT series
    // with the most slices: CT5N, 5 slices of 16 x 16 at z = -1.2375 .. 8.7625 (2.5 mm),
    // stored sum 1133400, sorted by position: a[0,0,0] 991, a[4,15,15] 295, a[2,8,3] 1047;
    // RescaleIntercept -1024, PixelSpacing 0.488281, IPP x, y = -72.199997, -143.
    for (const char* f : {"dicomdirtests/DICOMDIR", "dicomdirtests/DICOMDIR-implicit",
                          "dicomdirtests/DICOMDIR-nopatient"}) {
        SCOPED_TRACE(f);
        LoadedImage li = load_image(pydicom(f));
        const Grid& g = li.grid;
        ASSERT_EQ(g.dims, (std::array<int, 3>{16, 16, 5}));
        EXPECT_EQ(stored_sum(g), 1133400.0);
        EXPECT_EQ(g.stored(g.index(0, 0, 0)), 991);
        EXPECT_EQ(g.stored(g.index(15, 15, 4)), 295);
        EXPECT_EQ(g.stored(g.index(3, 8, 2)), 1047);
        EXPECT_EQ(g.rescale_intercept, -1024.0);
        EXPECT_NEAR(g.spacing().z, 2.5, 1e-6);
        Vec3 o = g.origin();
        EXPECT_NEAR(o.x, -72.199997, 1e-9);
        EXPECT_NEAR(o.y, -143.0, 1e-9);
        EXPECT_NEAR(o.z, -1.2375, 1e-9);
        EXPECT_TRUE(has_note(li, "holds 13 series")) << notes_of(li);
    }
    // The folder itself (recursively) finds the same series.
    EXPECT_EQ(load_image(pydicom("dicomdirtests")).grid.dims, (std::array<int, 3>{16, 16, 5}));
    // CT2 "Routine Brain": z = -99.48, then 103.02, 104.27, 105.52 -- 161 slices missing in
    // between: refused; the evenly spaced run of 3 is loaded (stored sum 1516062).
    LoadedImage ct2 =
        load_image(pydicom(dd) + "#series=1.3.6.1.4.1.5962.1.1.0.0.0.1196530851.28319.0.2");
    EXPECT_EQ(ct2.grid.dims, (std::array<int, 3>{16, 16, 3}));
    EXPECT_EQ(stored_sum(ct2.grid), 1516062.0);
    EXPECT_NEAR(ct2.grid.origin().z, 103.019997, 1e-9);
    EXPECT_TRUE(has_note(ct2, "refused to resample: 161 slices missing")) << notes_of(ct2);
    EXPECT_TRUE(has_note(ct2, "17106")) << notes_of(ct2);

    std::string info = dicom::describe(pydicom(dd));
    EXPECT_CONTAINS(info, "series (13)");
    EXPECT_CONTAINS(info, "1.3.6.1.4.1.5962.1.1.0.0.0.1194734704.16302.0.6");
    EXPECT_CONTAINS(info, "\"SmartScore - Gated 0.5 sec\"");
    EXPECT_CONTAINS(
        info, "5 slice(s) in 5 file(s); dims 16 x 16 x 5; spacing 0.488281 x 0.488281 x 2.5 mm");
    EXPECT_CONTAINS(info, "orientation 1 0 0  0 1 0");
}

TEST(DicomRealFiles, FilesWithoutPixelDataAndEmptyDicomdir) {
    // TINY_ALPHA: pydicom's 50 CT "images" without pixel data, with a DICOMDIR.
    if (have_pydicom("dicomdirtests/TINY_ALPHA/DICOMDIR")) {
        std::string err = error_of(pydicom("dicomdirtests/TINY_ALPHA/DICOMDIR"));
        EXPECT_CONTAINS(err, "no readable DICOM image series");
        EXPECT_CONTAINS(err, "IM000000: no pixel data");
        std::string info = dicom::describe(pydicom("dicomdirtests/TINY_ALPHA"));
        EXPECT_CONTAINS(info, "no pixel data (50 files)");
    }
    if (have_pydicom("dicomdirtests/DICOMDIR-empty.dcm")) {
        std::string err = error_of(pydicom("dicomdirtests/DICOMDIR-empty.dcm"));
        EXPECT_CONTAINS(err, "DICOMDIR-empty.dcm: the DICOMDIR lists no files");
    }
}

TEST(DicomRealFiles, NonImagesAndColourImagesAreRefusedClearly) {
    struct C {
        const char* file;
        const char* part;
    } cases[] = {
        {"rtplan.dcm", "not an image (RTPlanStorage, modality RTPLAN)"},
        {"reportsi.dcm", "not an image (BasicTextSRStorage, modality SR)"},
        {"waveform_ecg.dcm", "not an image"},
        {"UN_sequence.dcm", "no pixel data"},
        {"SC_rgb_rle.dcm", "colour image (SamplesPerPixel 3, RGB)"},
        {"ExplVR_BigEnd.dcm", "colour image"},
        {"MR_truncated.dcm", "truncated DICOM file"},
        // A value that runs past the end of the file: DCMTK says "invalid stream", mvr truncated.
        {"rtplan_truncated.dcm", "rtplan_truncated.dcm: truncated DICOM file (the file ends at byte"},
        {"JPEG2000-embedded-sequence-delimiter.dcm", "JPEG 2000 frame 1: corrupt code stream"},
    };
    for (const auto& c : cases) {
        if (!have_pydicom(c.file)) {
            continue;
        }
        std::string err = error_of(pydicom(c.file));
        EXPECT_CONTAINS(err, c.file);
        EXPECT_CONTAINS(err, c.part);
    }
}

TEST(DicomRealFiles, LiverSegmentation) {
    // liver_1frame.dcm (dcmqi; explicit LE) and liver_expb_1frame.dcm (explicit BE): BINARY
    // SEG, 512 x 512, one frame kept of three per-frame items (pydicom's single-frame
    // versions), segment 1 "Liver", RecommendedDisplayCIELabValue [41661, 41167, 40792],
    // PixelSpacing 0.810547, IPP [-235.2, -226.8, -128.69]; pixel_array sum 36233, set
    // pixels in rows 145 .. 366 and columns 79 .. 350, a[145, 254] = 1.
    for (const char* f : {"liver_1frame.dcm", "liver_expb_1frame.dcm"}) {
        if (!have_pydicom(f)) continue;
        SCOPED_TRACE(f);
        LoadedImage li = load_image(pydicom(f));
        const Grid& g = li.grid;
        ASSERT_EQ(g.dims, (std::array<int, 3>{512, 512, 1}));
        EXPECT_EQ(g.type, ScalarType::UInt8);
        EXPECT_EQ(stored_sum(g), 36233.0);
        EXPECT_EQ(g.stored(g.index(254, 145, 0)), 1);
        int lo_r = 1000, hi_r = -1, lo_c = 1000, hi_c = -1;
        for (int j = 0; j < 512; ++j)
            for (int i = 0; i < 512; ++i)
                if (g.stored(g.index(i, j, 0))) {
                    lo_r = std::min(lo_r, j), hi_r = std::max(hi_r, j);
                    lo_c = std::min(lo_c, i), hi_c = std::max(hi_c, i);
                }
        EXPECT_EQ(lo_r, 145);
        EXPECT_EQ(hi_r, 366);
        EXPECT_EQ(lo_c, 79);
        EXPECT_EQ(hi_c, 350);
        Vec3 o = g.origin();
        EXPECT_NEAR(o.x, -235.2, 1e-9);
        EXPECT_NEAR(o.y, -226.8, 1e-9);
        EXPECT_NEAR(o.z, -128.69, 1e-9);
        EXPECT_NEAR(g.spacing().x, 0.810547, 1e-12);
        ASSERT_EQ(li.segments.size(), 1u);
        EXPECT_EQ(li.segments[0].value, 1);
        EXPECT_EQ(li.segments[0].name, "Liver");
        // CIELab (63.57, 32.19, 30.74) -> sRGB (221, 130, 101): 3D Slicer's liver colour.
        EXPECT_NEAR(li.segments[0].color[0] * 255, 221, 0.6);
        EXPECT_NEAR(li.segments[0].color[1] * 255, 130, 0.6);
        EXPECT_NEAR(li.segments[0].color[2] * 255, 101, 0.6);
        EXPECT_TRUE(has_note(li, "3 items for 1 frames")) << notes_of(li);
        std::string info = dicom::describe(pydicom(f));
        EXPECT_CONTAINS(info, "Liver");
        EXPECT_CONTAINS(info, "221 130 101");
        EXPECT_CONTAINS(info, "1.2.392.200103.20080913.113635.1.2009.6.22.21.43.10.23430.1");
    }
}

TEST(DicomRealFiles, TransferSyntaxTable) {
    bool j2k = false, rle = false;
    for (const auto& t : dicom::transfer_syntaxes()) {
        if (t.uid == dicom::ts::kJ2kLossless) j2k = t.decoded;
        if (t.uid == dicom::ts::kRle) rle = t.decoded;
        if (t.uid == "1.2.840.10008.1.2.4.102") {
            EXPECT_FALSE(t.decoded);
        }
    }
    EXPECT_TRUE(j2k);
    EXPECT_TRUE(rle);
}
