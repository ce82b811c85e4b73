// Damaged files must give an mvr::Error naming the file and the problem, never a crash or
// an out-of-bounds read.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <random>
#include <string>

#include "loaders/image_io.h"
#include "plugin/base/error.h"
#include "tests/test_util.h"

namespace fs = std::filesystem;
using namespace mvr;
namespace mt = mvr::testing;

namespace {

Grid make_grid() {
    Grid g;
    g.dims = {20, 16, 10};
    g.type = ScalarType::Int16;
    g.set_geometry({1, 2, 3}, {0.5, 0.75, 2}, {1, 0, 0, 0, 1, 0, 0, 0, 1});
    g.allocate();
    std::mt19937 rng(7);
    for (size_t v = 0; v < g.voxel_count(); ++v)
        g.set_stored(v, static_cast<int16_t>(rng() & 0xffff));
    return g;
}

std::string error_of(const std::string& path) {
    try {
        load_image(path);
    } catch (const Error& e) {
        return e.what();
    }
    return "(no error)";
}

void cut_in_half(const std::string& path) {
    std::string s = mt::read_text(path);
    mt::write_text(path, s.substr(0, s.size() / 2));
}

#define EXPECT_CONTAINS(text, part) \
    EXPECT_NE(std::string(text).find(part), std::string::npos) << "message: " << (text)

}  // namespace

TEST(Corrupt, TruncatedData) {
    Grid g = make_grid();
    std::string dir = mt::temp_dir("corrupt_trunc");
    const size_t bytes = g.bytes();  // 6400
    struct C {
        const char* name;
        bool compress;
        const char* data_file;  // the file to cut: the image itself or its detached data
    } cases[] = {{"a.nii", false, nullptr},  {"a.nii.gz", true, nullptr},
                 {"a.nrrd", false, nullptr}, {"b.nrrd", true, nullptr},
                 {"a.nhdr", false, "a.raw"}, {"b.nhdr", true, "b.raw.gz"},
                 {"a.mha", false, nullptr},  {"b.mha", true, nullptr},
                 {"c.mhd", false, "c.raw"},  {"d.mhd", true, "d.zraw"}};
    for (const C& c : cases) {
        SCOPED_TRACE(c.name);
        std::string path = dir + "/" + c.name;
        SaveOptions so;
        so.compress = c.compress;
        save_image(g, path, so);
        std::string cut = c.data_file ? dir + "/" + c.data_file : path;
        cut_in_half(cut);
        std::string e = error_of(path);
        EXPECT_CONTAINS(e, cut);
        EXPECT_CONTAINS(
            e, "truncated voxel data: expected " + std::to_string(bytes) + " bytes, found ");
    }
    // Exact count for a raw NIfTI: 352 header bytes + 6400 data, cut to 3376.
    std::string nii = dir + "/a.nii";
    EXPECT_CONTAINS(error_of(nii), "truncated voxel data: expected 6400 bytes, found 3024");

    std::string vti = dir + "/a.vti";
    save_image(g, vti);
    cut_in_half(vti);
    EXPECT_CONTAINS(error_of(vti), vti);
}

TEST(Corrupt, FlippedHeaderByte) {
    Grid g = make_grid();
    std::string dir = mt::temp_dir("corrupt_flip");
    auto flip = [](const std::string& path, size_t at) {
        std::string s = mt::read_text(path);
        s[at] = static_cast<char>(s[at] ^ 0x40);
        mt::write_text(path, s);
    };
    SaveOptions raw;
    raw.compress = false;

    std::string nii = dir + "/size.nii";
    save_image(g, nii);
    flip(nii, 1);  // sizeof_hdr 348 -> 348 + 0x4000
    EXPECT_CONTAINS(error_of(nii), nii + ": not a NIfTI file (sizeof_hdr is");
    std::string nii2 = dir + "/magic.nii";
    save_image(g, nii2);
    flip(nii2, 344);  // "n+1"
    EXPECT_CONTAINS(error_of(nii2), nii2 + ": bad NIfTI-1 magic");
    std::string nii3 = dir + "/dim.nii";
    save_image(g, nii3);
    flip(nii3, 40);  // dim[0] = 3 -> 67
    EXPECT_CONTAINS(error_of(nii3), nii3 + ": invalid NIfTI dim[0] = 67");

    std::string nrrd = dir + "/m.nrrd";
    save_image(g, nrrd, raw);
    flip(nrrd, 0);
    EXPECT_CONTAINS(error_of(nrrd), nrrd + ": not a NRRD file");
    std::string nrrd2 = dir + "/sizes.nrrd";
    save_image(g, nrrd2, raw);
    std::string text = mt::read_text(nrrd2);
    flip(nrrd2, text.find("sizes: 20") + 7);  // "20" -> "r0"
    EXPECT_CONTAINS(error_of(nrrd2), nrrd2 + ":7: invalid size \"r0\"");

    std::string mha = dir + "/m.mha";
    save_image(g, mha, raw);
    text = mt::read_text(mha);
    flip(mha, text.find("ElementType") + 1);  // "ElementType" -> "E,ementType"
    EXPECT_CONTAINS(error_of(mha), mha + ":");
    EXPECT_CONTAINS(error_of(mha), "not a MetaImage header line");

    std::string vti = dir + "/m.vti";
    save_image(g, vti);
    flip(vti, 1);  // "<?xml" -> "<\x7fxml"
    EXPECT_CONTAINS(error_of(vti), vti);

    // A flipped byte inside gzip data fails the checksum (or the inflate itself).
    std::string gz = dir + "/d.nii.gz";
    save_image(g, gz);
    std::string z = mt::read_text(gz);
    flip(gz, z.size() / 2);
    std::string e = error_of(gz);
    EXPECT_CONTAINS(e, gz);
    EXPECT_CONTAINS(e, "corrupt compressed data");

    // A damaged checksum at the very end (gzip CRC-32 before the size, zlib Adler-32 last)
    // must be noticed although all voxel bytes were already inflated.
    std::string crc = dir + "/crc.nii.gz";
    save_image(g, crc);
    flip(crc, mt::read_text(crc).size() - 8);
    EXPECT_CONTAINS(error_of(crc), crc + ": corrupt compressed data (incorrect data check)");
    std::string adler = dir + "/adler.mha";
    save_image(g, adler);
    flip(adler, mt::read_text(adler).size() - 1);
    EXPECT_CONTAINS(error_of(adler), adler + ": corrupt compressed data (incorrect data check)");
}

TEST(Corrupt, MissingDataFile) {
    Grid g = make_grid();
    std::string dir = mt::temp_dir("corrupt_missing");
    save_image(g, dir + "/a.nhdr");
    fs::remove(dir + "/a.raw.gz");
    std::string e = error_of(dir + "/a.nhdr");
    EXPECT_CONTAINS(e, "a.nhdr");
    EXPECT_CONTAINS(e, "data file \"" + dir + "/a.raw.gz\" not found");
    save_image(g, dir + "/b.mhd");
    fs::remove(dir + "/b.zraw");
    e = error_of(dir + "/b.mhd");
    EXPECT_CONTAINS(e, "b.mhd");
    EXPECT_CONTAINS(e, "data file \"" + dir + "/b.zraw\" not found");
    EXPECT_CONTAINS(error_of(dir + "/nothing.nii"), dir + "/nothing.nii: file not found");
}

TEST(Corrupt, UnknownType) {
    Grid g = make_grid();
    std::string dir = mt::temp_dir("corrupt_type");
    std::string nii = dir + "/t.nii";
    save_image(g, nii);
    std::string s = mt::read_text(nii);
    int16_t complex64 = 32;
    std::memcpy(&s[70], &complex64, 2);
    mt::write_text(nii, s);
    EXPECT_CONTAINS(error_of(nii), nii + ": unsupported NIfTI datatype 32 (complex64)");

    SaveOptions raw;
    raw.compress = false;
    std::string nrrd = dir + "/t.nrrd";
    save_image(g, nrrd, raw);
    s = mt::read_text(nrrd);
    s.replace(s.find("type: short"), 11, "type: quux!");
    mt::write_text(nrrd, s);
    EXPECT_CONTAINS(error_of(nrrd), nrrd + ":4: unknown NRRD type \"quux!\"");

    std::string mha = dir + "/t.mha";
    save_image(g, mha, raw);
    s = mt::read_text(mha);
    s.replace(s.find("MET_SHORT"), 9, "MET_QUUXY");
    mt::write_text(mha, s);
    EXPECT_CONTAINS(error_of(mha), "unsupported ElementType MET_QUUXY");
    EXPECT_CONTAINS(error_of(mha), mha);

    std::string vti = dir + "/t.vti";
    mt::write_text(vti,
                   "<?xml version=\"1.0\"?>\n"
                   "<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\">\n"
                   "<ImageData WholeExtent=\"0 0 0 0 0 0\" Origin=\"0 0 0\" Spacing=\"1 1 1\">\n"
                   "<Piece Extent=\"0 0 0 0 0 0\"><PointData Scalars=\"s\">\n"
                   "<DataArray type=\"Int64\" Name=\"s\" format=\"ascii\">1</DataArray>\n"
                   "</PointData></Piece></ImageData></VTKFile>\n");
    EXPECT_CONTAINS(error_of(vti), vti + ": unsupported VTK scalar type");
}

TEST(Corrupt, AbsurdAndInvalidDimensions) {
    Grid g = make_grid();
    std::string dir = mt::temp_dir("corrupt_dims");
    std::string nii = dir + "/big.nii";
    save_image(g, nii);
    std::string s = mt::read_text(nii);
    int16_t big = 32767;
    for (int i = 1; i <= 3; ++i) std::memcpy(&s[40 + 2 * i], &big, 2);
    int16_t float64 = 64, bitpix = 64;
    std::memcpy(&s[70], &float64, 2);
    std::memcpy(&s[72], &bitpix, 2);
    mt::write_text(nii, s);
    EXPECT_CONTAINS(error_of(nii), nii + ": image size is absurdly large");
    int16_t zero = 0;
    std::memcpy(&s[42], &zero, 2);
    mt::write_text(nii, s);
    EXPECT_CONTAINS(error_of(nii), nii + ": invalid image size 0");

    // Plausible but false sizes must fail on the data, without allocating the claim.
    std::string nrrd = dir + "/claim.nrrd";
    mt::write_text(nrrd,
                   "NRRD0004\ntype: double\ndimension: 3\nsizes: 4000 4000 4000\n"
                   "encoding: gzip\nendian: little\n\n");
    EXPECT_CONTAINS(error_of(nrrd), nrrd + ": truncated voxel data: expected 512000000000");
    std::string nrrd2 = dir + "/neg.nrrd";
    mt::write_text(nrrd2, "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 -1 4\nencoding: raw\n\n");
    EXPECT_CONTAINS(error_of(nrrd2), nrrd2 + ":4: invalid size \"-1\"");
    std::string nrrd3 = dir + "/ovf.nrrd";
    mt::write_text(nrrd3,
                   "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 9223372036854775807 "
                   "9223372036854775807 2\nencoding: raw\n\n");
    EXPECT_CONTAINS(error_of(nrrd3), nrrd3 + ": image size is absurdly large");
}

TEST(Corrupt, RandomDamageNeverCrashes) {
    // Damage headers (random bytes, or characters that matter to text headers) and truncate
    // anywhere: each load either succeeds or throws mvr::Error naming the file; nothing else
    // may escape. MVR_FUZZ_TRIALS raises the count for runs under a sanitizer.
    int trials = 150;
    if (const char* env = std::getenv("MVR_FUZZ_TRIALS")) trials = std::max(1, std::atoi(env));
    Grid g = make_grid();
    g.dims = {6, 5, 4};
    g.allocate();
    std::string dir = mt::temp_dir("corrupt_fuzz");
    std::mt19937 rng(12345);
    const char interesting[] = "0123456789- \n:=(),%#.e";
    struct F {
        const char* name;
        bool compress;
        const char* data_file;
    } files[] = {
        {"f.nii", false, nullptr}, {"f.nii.gz", true, nullptr}, {"f.nrrd", false, nullptr},
        {"g.nrrd", true, nullptr}, {"f.nhdr", false, "f.raw"},  {"f.mha", false, nullptr},
        {"g.mha", true, nullptr},  {"h.mhd", false, "h.raw"},   {"seg.seg.nrrd", false, nullptr}};
    for (const F& f : files) {
        std::string path = dir + "/" + f.name;
        SaveOptions so;
        so.compress = f.compress;
        if (std::string(f.name) == "seg.seg.nrrd") {
            LabelInfo a;
            a.value = 3;
            a.name = "x";
            so.segments = {a};
        }
        save_image(g, path, so);
        const std::string good = mt::read_text(path);
        size_t header = good.size() - (f.data_file ? 0 : g.bytes());
        if (f.compress) header = std::min<size_t>(good.size(), 400);
        for (int trial = 0; trial < trials; ++trial) {
            std::string s = good;
            if (trial % 3 == 0) {
                s.resize(rng() % s.size());
            } else {
                size_t span = std::max<size_t>(1, std::min(s.size(), header + 8));
                for (int k = 0; k < 1 + trial % 4; ++k) {
                    size_t at = rng() % span;
                    s[at] = trial % 2 ? static_cast<char>(rng() & 0xff)
                                      : interesting[rng() % (sizeof interesting - 1)];
                }
            }
            mt::write_text(path, s);
            try {
                LoadedImage li = load_image(path);
                EXPECT_EQ(li.grid.data->size(), li.grid.bytes());
            } catch (const Error& e) {
                EXPECT_CONTAINS(e.what(), f.name);
            } catch (const std::exception& e) {
                ADD_FAILURE() << f.name << " trial " << trial << ": non-mvr exception " << e.what();
            }
        }
    }
}

TEST(Corrupt, ChecksumInALaterReadChunk) {
    // The reader inflates input in 256 KiB chunks. When a file's CRC-32 lies past the first
    // chunk while all voxel bytes come from it, the CRC is only checked if the reader
    // goes on to the stream's end. Find such a file size with incompressible data.
    const size_t chunk = 256 * 1024;
    std::string dir = mt::temp_dir("corrupt_chunk");
    std::mt19937 rng(99);
    std::vector<int16_t> noise(140000);
    for (auto& x : noise) x = static_cast<int16_t>(rng() & 0xffff);
    bool found = false;
    for (int n = 130800; n < 131200 && !found; ++n) {
        Grid g;
        g.dims = {n, 1, 1};
        g.type = ScalarType::Int16;
        g.allocate();
        std::memcpy(g.data->data(), noise.data(), g.bytes());
        std::string path = dir + "/n.nii.gz";
        save_image(g, path, {}, true);
        size_t size = fs::file_size(path);
        // Deflate data within the first chunk, the CRC-32 (size - 8 .. size - 4) not.
        if (size < chunk + 5 || size > chunk + 8) continue;
        found = true;
        std::string s = mt::read_text(path);
        s[s.size() - 8] = static_cast<char>(s[s.size() - 8] ^ 1);
        mt::write_text(path, s);
        EXPECT_CONTAINS(error_of(path), path + ": corrupt compressed data (incorrect data check)");
    }
    EXPECT_TRUE(found) << "no file size with the gzip trailer in the second read chunk";
}
