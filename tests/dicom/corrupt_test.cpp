// Damaged DICOM: truncated copies, flipped bytes, a text file named .dcm, broken DICOMDIRs,
// foreign objects in a series folder. Always an mvr::Error naming the file (or a load with a
// note), never a crash or a hang; a folder with one bad file still loads the rest.
#include <chrono>
#include <random>

#include "tests/dicom/dicom_fixtures.h"

using namespace mvr;
using namespace mvr::dicom_test;
namespace mt = mvr::testing;

namespace {

// Loads `path`; an mvr::Error is fine, anything else (another exception, a crash) fails.
// Returns true when it loaded.
bool loads_or_fails_cleanly(const std::string& path, std::string* message = nullptr) {
    try {
        LoadedImage li = load_image(path);
        // What loads must be consistent (load_image checks buffer size and geometry).
        EXPECT_EQ(li.grid.data->size(), li.grid.bytes());
        return true;
    } catch (const Error& e) {
        if (message) *message = e.what();
        return false;
    } catch (const std::exception& e) {
        ADD_FAILURE() << path << ": not an mvr::Error: " << e.what();
        return false;
    }
}

}  // namespace

TEST(DicomCorrupt, TruncatedCopiesFailNamingTheFile) {
    std::string dir = mt::temp_dir("dicom_truncated");
    for (const char* name :
         {"CT_small.dcm", "MR_small_RLE.dcm", "MR_small_jpeg_ls_lossless.dcm",
          "MR_small_jp2klossless.dcm", "JPGExtended.dcm", "liver_1frame.dcm", "rtdose_rle.dcm"}) {
        if (!have_pydicom(name)) continue;
        std::vector<uint8_t> bytes = read_bytes(pydicom(name));
        for (double frac : {0.0, 0.05, 0.3, 0.5, 0.9, 0.99}) {
            size_t keep = static_cast<size_t>(frac * bytes.size());
            if (frac == 0.0) keep = 131;  // preamble, no DICM
            std::string path = dir + "/cut_" + std::to_string(keep) + "_" + name;
            write_bytes(path, std::vector<uint8_t>(bytes.begin(), bytes.begin() + keep));
            std::string msg;
            EXPECT_FALSE(loads_or_fails_cleanly(path, &msg)) << path;
            EXPECT_CONTAINS(msg, path);
        }
    }
    // The truncated file pydicom ships.
    if (have_pydicom("MR_truncated.dcm")) {
        EXPECT_CONTAINS(error_of(pydicom("MR_truncated.dcm")), "truncated DICOM file");
    }
}

TEST(DicomCorrupt, FlippedBytesNeverCrash) {
    // Random damage to headers, compressed streams and bit-packed SEG frames, in every codec
    // path (dcmdata, dcmjpeg, dcmjpls, openjp2, our RLE decoder). DCMTK 3.6.7's own RLE
    // decoder crashed on one of these (rtdose_rle.dcm, one byte flipped at offset 1810).
    std::string dir = mt::temp_dir("dicom_flipped");
    const char* names[] = {"MR_small.dcm",
                           "MR_small_RLE.dcm",
                           "MR_small_jpeg_ls_lossless.dcm",
                           "MR_small_jp2klossless.dcm",
                           "JPGExtended.dcm",
                           "liver_1frame.dcm",
                           "rtdose_rle.dcm",
                           "CT_small.dcm"};
    auto start = std::chrono::steady_clock::now();
    size_t loaded = 0, failed = 0;
    for (const char* name : names) {
        if (!have_pydicom(name)) continue;
        std::vector<uint8_t> orig = read_bytes(pydicom(name));
        for (int v = 0; v < 60; ++v) {
            std::mt19937 rng(1000u * static_cast<unsigned>(v) + 17u);
            std::vector<uint8_t> b = orig;
            if (v == 0) {
                b[1810 % b.size()] ^= 0xC9;  // the byte that crashed DCMTK's RLE decoder
            } else if (v % 2) {
                int k = 1 + static_cast<int>(rng() % 8);
                for (int i = 0; i < k; ++i)
                    b[rng() % b.size()] ^= static_cast<uint8_t>(1 + rng() % 255);
            } else {  // a burst in the header region, where lengths and sizes live
                size_t at = 128 + rng() % std::min<size_t>(b.size() - 128, 1500);
                for (int i = 0; i < 4; ++i)
                    b[std::min(b.size() - 1, at + rng() % 48)] = static_cast<uint8_t>(rng());
            }
            std::string path = dir + "/" + std::to_string(v) + "_" + name;
            write_bytes(path, b);
            std::string msg;
            if (loads_or_fails_cleanly(path, &msg)) {
                ++loaded;
            } else {
                ++failed;
                EXPECT_CONTAINS(msg, path);
            }
            fs::remove(path);
        }
    }
    EXPECT_GT(failed, 50u);
    EXPECT_GT(loaded, 50u);  // damaged pixel values alone still load
    double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EXPECT_LT(seconds, 120.0);  // no hang
}

TEST(DicomCorrupt, TextFileNamedDcm) {
    std::string dir = mt::temp_dir("dicom_text");
    mt::write_text(dir + "/notes.dcm", "This is not DICOM, just a note someone saved as .dcm\n");
    EXPECT_EQ(format_from_path(dir + "/notes.dcm"), ImageFormat::Dicom);
    std::string err = error_of(dir + "/notes.dcm");
    EXPECT_CONTAINS(err, dir + "/notes.dcm");
    EXPECT_CONTAINS(err, "not a DICOM file");
    mt::write_text(dir + "/empty.dcm", "");
    EXPECT_CONTAINS(error_of(dir + "/empty.dcm"), "not a DICOM file (only 0 bytes");
}

TEST(DicomCorrupt, FolderWithBadFilesLoadsTheRest) {
    Grid g = ramp_grid(12, 10, 12);
    std::string dir = mt::temp_dir("dicom_bad_in_folder");
    std::vector<std::string> files = dicom::write_series(g, dir);
    // One slice truncated, one with flipped header bytes, a text file named .dcm, an RT
    // plan (a non-image object) and a README.
    // The slice is cut in the middle of its pixel data, the file's last element (12 x 10
    // int16 values): a place that does not move with the length of the generated UIDs (process
    // id, time), as half the file's length did.
    const size_t pixel_bytes = 12 * 10 * 2;
    {
        std::vector<uint8_t> b = read_bytes(files[4]);
        ASSERT_GT(b.size(), pixel_bytes + 12 + 132);
        b.resize(b.size() - pixel_bytes / 2);
        write_bytes(files[4], b);
    }
    mt::write_text(dir + "/junk.dcm", "not dicom");
    mt::write_text(dir + "/README", "exported by a scanner");
    if (have_pydicom("rtplan.dcm")) fs::copy_file(pydicom("rtplan.dcm"), dir + "/plan.dcm");
    LoadedImage li = load_image(dir);
    std::string n = notes_of(li);
    EXPECT_CONTAINS(n, "could not read " + files[4] + ": truncated DICOM file (the file ends at byte");
    EXPECT_CONTAINS(n, "inside element (7FE0,0010)");
    EXPECT_CONTAINS(n, "junk.dcm: not a DICOM file");
    EXPECT_CONTAINS(n, "plan.dcm: not an image (RTPlanStorage, modality RTPLAN)");
    EXPECT_EQ(n.find("README"), std::string::npos) << n;  // ordinary non-DICOM files: quiet
    // The missing slice is interpolated; everything else is exact.
    EXPECT_CONTAINS(n, "missing slices: 1 slice(s)");
    ASSERT_EQ(li.grid.dims, g.dims);
    for (int k = 0; k < 12; ++k) {
        if (k == 4) continue;
        for (int i = 0; i < 12; ++i)
            ASSERT_EQ(li.grid.value(li.grid.index(i, 5, k)), g.value(g.index(i, 5, k)));
    }
    std::string info = dicom::describe(dir);
    EXPECT_CONTAINS(info, files[4] + ": truncated DICOM file");
    EXPECT_CONTAINS(info, "junk.dcm: not a DICOM file");
}

// A generated slice cut at every length from the DICM marker on: a cut inside an element (its
// header or its value) is always "truncated DICOM file", never "invalid stream" (DCMTK's word
// for a value that runs past the end of the file). A cut exactly between two elements reads as
// a complete, shorter data set, and nothing in it says more was meant to follow: without the
// pixel data it is "no pixel data" (or, before the SOP class, "not an image").
TEST(DicomCorrupt, EveryCutInsideAnElementSaysTruncated) {
    Grid g = ramp_grid(6, 5, 3);
    std::string dir = mt::temp_dir("dicom_every_cut");
    std::vector<std::string> files = dicom::write_series(g, dir);
    std::vector<uint8_t> b = read_bytes(files[1]);
    const size_t pixel_value = b.size() - 6 * 5 * 2;  // the pixel data is the last element
    int truncated = 0, between = 0;
    for (size_t n = 132; n < b.size(); ++n) {
        std::string path = dir + "/cut.dcm";
        write_bytes(path, std::vector<uint8_t>(b.begin(), b.begin() + static_cast<long>(n)));
        std::string err = error_of(path);
        if (err.find("truncated DICOM file") != std::string::npos) {
            ++truncated;
        } else {
            // Between elements: a shorter data set, without SOP class early on.
            ++between;
            ASSERT_TRUE(err.find("no pixel data") != std::string::npos ||
                        err.find("not an image (no SOP class)") != std::string::npos)
                << "cut at " << n << ": " << err;
            ASSERT_LE(n, pixel_value - 12) << "a cut inside the pixel data must say truncated";
        }
        if (n > pixel_value) {
            ASSERT_NE(err.find("inside element (7FE0,0010)"), std::string::npos) << n << ": " << err;
        }
    }
    // Most lengths cut inside an element; the boundaries are the few dozen element ends.
    EXPECT_GT(truncated, 10 * between) << truncated << " truncated, " << between << " between";
    EXPECT_GT(between, 0);
}

TEST(DicomCorrupt, BrokenDicomdirFallsBackToTheFolder) {
    Grid g = ramp_grid(8, 8, 6);
    std::string dir = mt::temp_dir("dicom_broken_dicomdir");
    dicom::SeriesWriteOptions o;
    o.write_dicomdir = true;
    std::vector<std::string> files = dicom::write_series(g, dir, o);
    std::string dd = dir + "/DICOMDIR";
    // A DICOMDIR naming a file that is gone: the others load, the missing one is named.
    fs::remove(files[5]);
    LoadedImage a = load_image(dd);
    EXPECT_CONTAINS(notes_of(a), "do not exist: IM000006");
    EXPECT_EQ(a.grid.dims[2], 5);
    // A truncated DICOMDIR: the folder is scanned instead, and the note says so.
    std::vector<uint8_t> b = read_bytes(dd);
    b.resize(b.size() * 2 / 3);
    write_bytes(dd, b);
    LoadedImage c = load_image(dd);
    EXPECT_CONTAINS(notes_of(c), dd + ": broken DICOMDIR");
    EXPECT_CONTAINS(notes_of(c), "scanned the folder");
    EXPECT_EQ(c.grid.dims[2], 5);
    // Garbage named DICOMDIR, alone in its folder: a clear error.
    std::string lone = mt::temp_dir("dicom_lone_dicomdir");
    mt::write_text(lone + "/DICOMDIR", "garbage");
    std::string err = error_of(lone + "/DICOMDIR");
    EXPECT_CONTAINS(err, lone + "/DICOMDIR");
    EXPECT_CONTAINS(err, "broken DICOMDIR");
}
