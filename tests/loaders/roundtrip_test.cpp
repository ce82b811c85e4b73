// Every writable format must give back what it was given: values, type and geometry
// (including an oblique direction and a non-zero origin).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>

#include "loaders/image_io.h"
#include "plugin/base/error.h"
#include "tests/test_util.h"

namespace fs = std::filesystem;
using namespace mvr;
namespace mt = mvr::testing;

namespace {

// 20 degrees about a tilted axis, non-uniform spacing, an origin away from 0.
void set_oblique_geometry(Grid& g) {
    Mat4 r = Mat4::rotate(20.0, {1.0, 2.0, 0.5});
    std::array<double, 9> dir{};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) dir[i * 3 + j] = r(i, j);
    g.set_geometry({-12.5, 30.25, 101.0}, {0.7, 1.3, 2.9}, dir);
}

Grid make_int16() {
    Grid g;
    g.dims = {7, 5, 4};
    g.type = ScalarType::Int16;
    set_oblique_geometry(g);
    g.allocate();
    size_t n = g.voxel_count();
    // Spread over the whole range, both extremes included.
    for (size_t v = 0; v < n; ++v)
        g.set_stored(v, std::round(-32768.0 + 65535.0 * static_cast<double>(v) / (n - 1)));
    return g;
}

Grid make_uint8() {
    Grid g;
    g.dims = {6, 4, 3};
    g.type = ScalarType::UInt8;
    set_oblique_geometry(g);
    g.allocate();
    for (size_t v = 0; v < g.voxel_count(); ++v) g.set_stored(v, (v * 37) % 256);
    return g;
}

Grid make_float32() {
    Grid g;
    g.dims = {5, 3, 6};
    g.type = ScalarType::Float32;
    set_oblique_geometry(g);
    g.allocate();
    for (size_t v = 0; v < g.voxel_count(); ++v) g.set_stored(v, std::sin(v * 0.37) * 1e3 + 0.125);
    return g;
}

void expect_same_values(const Grid& a, const Grid& b) {
    ASSERT_EQ(a.dims, b.dims);
    ASSERT_EQ(a.type, b.type) << scalar_name(a.type) << " vs " << scalar_name(b.type);
    ASSERT_EQ(a.bytes(), b.bytes());
    size_t bad = 0;
    for (size_t v = 0; v < a.voxel_count(); ++v)
        if (a.stored(v) != b.stored(v)) ++bad;
    EXPECT_EQ(bad, 0u) << "voxels differ";
}

// Absolute tolerance `abs` plus `rel` times the largest matrix element.
void expect_geometry(const Grid& want, const Grid& got, double abs, double rel) {
    double scale = 0;
    for (double x : want.index_to_world.m) scale = std::max(scale, std::fabs(x));
    double tol = abs + rel * scale;
    EXPECT_LE(max_abs_diff(want.index_to_world, got.index_to_world), tol)
        << "want " << want.index_to_world.str() << "\n got " << got.index_to_world.str();
}

struct Case {
    std::string name;
    bool compress;
    double abs, rel;  // geometry tolerance; NIfTI-1 keeps float32
};

const Case kCases[] = {
    {"a.nii", false, 1e-6, 1e-5}, {"a.nii.gz", true, 1e-6, 1e-5}, {"a.nrrd", true, 1e-6, 0},
    {"b.nrrd", false, 1e-6, 0},   {"a.nhdr", true, 1e-6, 0},      {"b.nhdr", false, 1e-6, 0},
    {"a.mha", true, 1e-6, 0},     {"b.mha", false, 1e-6, 0},      {"a.mhd", false, 1e-6, 0},
    {"b.mhd", true, 1e-6, 0},     {"a.vti", true, 1e-6, 0},       {"b.vti", false, 1e-6, 0},
};

void round_trip_all(const Grid& g, const std::string& tag) {
    std::string dir = mt::temp_dir("roundtrip_" + tag);
    for (const Case& c : kCases) {
        SCOPED_TRACE(c.name + (c.compress ? " compressed" : " raw"));
        std::string path = dir + "/" + c.name;
        SaveOptions so;
        so.compress = c.compress;
        ASSERT_NO_THROW(save_image(g, path, so));
        EXPECT_FALSE(fs::exists(path + ".tmp"));
        LoadedImage li;
        ASSERT_NO_THROW(li = load_image(path));
        EXPECT_EQ(li.format, format_from_path(path));
        expect_same_values(g, li.grid);
        expect_geometry(g, li.grid, c.abs, c.rel);
        EXPECT_TRUE(same_geometry(g, li.grid, 1e-5));
        EXPECT_DOUBLE_EQ(li.grid.rescale_slope, g.rescale_slope);
        EXPECT_NEAR(li.grid.rescale_intercept, g.rescale_intercept, 1e-6);
    }
}

}  // namespace

TEST(RoundTrip, Int16ObliqueAllFormats) { round_trip_all(make_int16(), "int16"); }

TEST(RoundTrip, UInt8AllFormats) { round_trip_all(make_uint8(), "uint8"); }

TEST(RoundTrip, Float32AllFormats) { round_trip_all(make_float32(), "float32"); }

TEST(RoundTrip, RescaleKept) {
    Grid g = make_int16();
    g.rescale_slope = 0.5;
    g.rescale_intercept = -1024;
    round_trip_all(g, "rescale");
}

TEST(RoundTrip, OtherTypesKeepTheirType) {
    for (ScalarType t : {ScalarType::Int8, ScalarType::UInt16, ScalarType::Int32,
                         ScalarType::UInt32, ScalarType::Float64}) {
        Grid g;
        g.dims = {3, 2, 2};
        g.type = t;
        set_oblique_geometry(g);
        g.allocate();
        for (size_t v = 0; v < g.voxel_count(); ++v) g.set_stored(v, static_cast<double>(v) + 1);
        SCOPED_TRACE(scalar_name(t));
        round_trip_all(g, scalar_name(t));
    }
}

TEST(RoundTrip, NiftiFileIsRasOnDisk) {
    // An LPS identity grid must be written with the RAS sform diag(-1, -1, 1): read the
    // srow_x[0] float at byte 280 of the header.
    Grid g;
    g.dims = {2, 2, 2};
    g.type = ScalarType::UInt8;
    g.allocate();
    std::string path = mt::temp_dir("nifti_ras") + "/x.nii";
    save_image(g, path);
    std::string bytes = mt::read_text(path);
    ASSERT_GE(bytes.size(), 352u);
    float srow_x0, srow_y1, srow_z2;
    std::memcpy(&srow_x0, bytes.data() + 280, 4);
    std::memcpy(&srow_y1, bytes.data() + 296 + 4, 4);
    std::memcpy(&srow_z2, bytes.data() + 312 + 8, 4);
    EXPECT_EQ(srow_x0, -1.0f);
    EXPECT_EQ(srow_y1, -1.0f);
    EXPECT_EQ(srow_z2, 1.0f);
    int16_t qform_code, sform_code;
    std::memcpy(&qform_code, bytes.data() + 252, 2);
    std::memcpy(&sform_code, bytes.data() + 254, 2);
    EXPECT_GT(qform_code, 0);
    EXPECT_GT(sform_code, 0);
}

TEST(RoundTrip, NiftiQformAloneGivesTheSameGeometry) {
    // Zero the sform code of a written file: the qform must carry the same oblique geometry.
    Grid g = make_int16();
    std::string path = mt::temp_dir("nifti_qform") + "/q.nii";
    save_image(g, path);
    std::string bytes = mt::read_text(path);
    int16_t zero = 0;
    std::memcpy(&bytes[254], &zero, 2);
    mt::write_text(path, bytes);
    LoadedImage li = load_image(path);
    expect_geometry(g, li.grid, 1e-5, 1e-5);
    bool noted = false;
    for (const auto& n : li.notes) noted |= n.find("qform used") != std::string::npos;
    EXPECT_TRUE(noted);
}

TEST(RoundTrip, NiftiMirroredDirection) {
    // A left-handed index frame needs qfac = -1 in the qform.
    Grid g = make_int16();
    for (int r = 0; r < 3; ++r) g.index_to_world(r, 2) = -g.index_to_world(r, 2);
    std::string path = mt::temp_dir("nifti_mirror") + "/m.nii";
    save_image(g, path);
    std::string bytes = mt::read_text(path);
    int16_t zero = 0;
    std::memcpy(&bytes[254], &zero, 2);  // force the qform
    mt::write_text(path, bytes);
    expect_geometry(g, load_image(path).grid, 1e-5, 1e-5);
}

TEST(RoundTrip, LargeDimensionWritesNifti2) {
    // NIfTI-1 cannot hold a dimension over 32767.
    Grid g;
    g.dims = {40000, 1, 2};
    g.type = ScalarType::Int16;
    set_oblique_geometry(g);
    g.allocate();
    for (size_t v = 0; v < g.voxel_count(); ++v) g.set_stored(v, static_cast<double>(v % 30000));
    std::string path = mt::temp_dir("nifti2") + "/big.nii.gz";
    save_image(g, path);
    LoadedImage li = load_image(path);
    expect_same_values(g, li.grid);
    expect_geometry(g, li.grid, 1e-9, 1e-12);  // NIfTI-2 keeps doubles
    ASSERT_FALSE(li.notes.empty());
    EXPECT_EQ(li.notes[0], "NIfTI-2");
}

TEST(RoundTrip, StackInt16WithOffset) {
    Grid g = make_int16();
    std::string dir = mt::temp_dir("stack_rt") + "/slices";
    SaveOptions so;
    so.stack_offset = 32768;
    save_image(g, dir, so);
    for (int k = 0; k < 4; ++k) {
        char name[32];
        std::snprintf(name, sizeof name, "/slice_%04d.png", k);
        EXPECT_TRUE(fs::exists(dir + name)) << name;
    }
    LoadOptions lo;
    lo.stack.spacing = {0.7, 1.3, 2.9};
    lo.stack.origin = {-12.5, 30.25, 101.0};
    lo.stack.rescale_intercept = -32768;
    LoadedImage li = load_image(dir, lo);
    EXPECT_EQ(li.format, ImageFormat::Stack);
    ASSERT_EQ(li.grid.dims, g.dims);
    EXPECT_EQ(li.grid.type, ScalarType::UInt16);
    for (size_t v = 0; v < g.voxel_count(); ++v) ASSERT_EQ(li.grid.value(v), g.stored(v)) << v;
    Vec3 s = li.grid.spacing();
    EXPECT_NEAR(s.x, 0.7, 1e-12);
    EXPECT_NEAR(s.z, 2.9, 1e-12);
    EXPECT_NEAR(li.grid.origin().y, 30.25, 1e-12);
    EXPECT_EQ(li.grid.index_to_world(0, 1), 0.0);  // stacks have the identity direction
}

TEST(RoundTrip, StackRefusesValuesThatDoNotFit) {
    Grid g = make_int16();  // negative values, no offset
    std::string dir = mt::temp_dir("stack_clip") + "/slices";
    try {
        save_image(g, dir);
        FAIL() << "negative values without an offset must not be clipped silently";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("-32768"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("offset"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(dir + "/slice_0000.png"));
}

TEST(RoundTrip, SegNrrdSegments) {
    Grid g;
    g.dims = {6, 5, 4};
    g.type = ScalarType::UInt8;
    set_oblique_geometry(g);
    g.allocate();
    for (int k = 0; k < 4; ++k)
        for (int j = 0; j < 5; ++j)
            for (int i = 0; i < 6; ++i) g.set_stored(g.index(i, j, k), i < 2 ? 0 : (j < 3 ? 3 : 7));
    SaveOptions so;
    LabelInfo a;
    a.value = 3;
    a.name = "liver";
    a.color = {0.75, 0.5, 0.25};
    LabelInfo b;
    b.value = 7;
    b.name = "left kidney";
    b.color = {0.1, 0.2, 0.3};
    so.segments = {a, b};
    std::string path = mt::temp_dir("segnrrd") + "/labels.seg.nrrd";
    save_image(g, path, so);

    std::string text = mt::read_text(path);
    EXPECT_NE(text.find("Segment0_LabelValue:=3\n"), std::string::npos);
    EXPECT_NE(text.find("Segment1_Name:=left kidney\n"), std::string::npos);
    EXPECT_NE(text.find("Segment1_Layer:=0\n"), std::string::npos);
    EXPECT_NE(text.find("Segment0_Extent:=2 5 0 2 0 3\n"), std::string::npos);
    EXPECT_NE(text.find("Segmentation_MasterRepresentation:=Binary labelmap"), std::string::npos);

    LoadedImage li = load_image(path);
    expect_same_values(g, li.grid);
    expect_geometry(g, li.grid, 1e-6, 0);
    ASSERT_EQ(li.segments.size(), 2u);
    EXPECT_EQ(li.segments[0].value, 3);
    EXPECT_EQ(li.segments[0].name, "liver");
    EXPECT_DOUBLE_EQ(li.segments[0].color[0], 0.75);
    EXPECT_DOUBLE_EQ(li.segments[0].color[2], 0.25);
    EXPECT_EQ(li.segments[1].value, 7);
    EXPECT_EQ(li.segments[1].name, "left kidney");
    EXPECT_DOUBLE_EQ(li.segments[1].color[1], 0.2);
}

TEST(SaveImage, RefusesToOverwrite) {
    Grid g = make_uint8();
    std::string dir = mt::temp_dir("overwrite");
    for (const char* name : {"x.nii.gz", "x.nrrd", "x.nhdr", "x.mha", "x.mhd", "x.vti"}) {
        std::string path = dir + "/" + name;
        save_image(g, path);
        std::string before = mt::read_text(path);
        try {
            save_image(make_int16(), path);
            ADD_FAILURE() << name << " was overwritten";
        } catch (const Error& e) {
            EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
        }
        EXPECT_EQ(mt::read_text(path), before) << name;
        // With overwrite the new image replaces the old one.
        save_image(make_int16(), path, {}, true);
        EXPECT_EQ(load_image(path).grid.type, ScalarType::Int16) << name;
    }
    // Stack directory: refused when not empty.
    std::string sdir = dir + "/stack";
    save_image(g, sdir);
    EXPECT_THROW(save_image(g, sdir), Error);
    EXPECT_NO_THROW(save_image(g, sdir, {}, true));
    // A detached data file in the way is refused too, naming it.
    std::string raw_in_way = dir + "/y.raw.gz";
    mt::write_text(raw_in_way, "precious");
    try {
        save_image(g, dir + "/y.nhdr");
        ADD_FAILURE() << "y.raw.gz was overwritten";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("y.raw.gz"), std::string::npos) << e.what();
    }
    EXPECT_EQ(mt::read_text(raw_in_way), "precious");
}

TEST(SaveImage, FailedWriteKeepsTheOldFile) {
    // Writes go through path.tmp; block that name and the overwrite must fail without
    // touching the existing file.
    std::string dir = mt::temp_dir("failed_write");
    for (const char* name : {"x.nii", "x.nrrd", "x.mha", "x.vti"}) {
        std::string path = dir + "/" + name;
        save_image(make_uint8(), path);
        std::string before = mt::read_text(path);
        fs::create_directory(path + ".tmp");
        EXPECT_THROW(save_image(make_int16(), path, {}, true), Error) << name;
        EXPECT_EQ(mt::read_text(path), before) << name;
    }
    EXPECT_THROW(save_image(make_uint8(), dir + "/no/such/dir/x.nii"), Error);
    EXPECT_THROW(save_image(make_uint8(), dir + "/x.unknown"), Error);
}

TEST(SaveImage, FormatFromPath) {
    EXPECT_EQ(format_from_path("a/b.nii"), ImageFormat::Nifti);
    EXPECT_EQ(format_from_path("a/b.NII.GZ"), ImageFormat::Nifti);
    EXPECT_EQ(format_from_path("b.seg.nrrd"), ImageFormat::Nrrd);
    EXPECT_EQ(format_from_path("b.nhdr"), ImageFormat::Nrrd);
    EXPECT_EQ(format_from_path("b.mha"), ImageFormat::MetaImage);
    EXPECT_EQ(format_from_path("b.mhd"), ImageFormat::MetaImage);
    EXPECT_EQ(format_from_path("b.vti"), ImageFormat::Vti);
    EXPECT_EQ(format_from_path("s/slice_%04d.png"), ImageFormat::Stack);
    EXPECT_EQ(format_from_path("s/*.png"), ImageFormat::Stack);
    EXPECT_EQ(format_from_path(mt::temp_dir("fmt_dir")), ImageFormat::Stack);
    EXPECT_EQ(format_from_path("b.txt"), ImageFormat::Unknown);
    EXPECT_STREQ(format_name(ImageFormat::Nifti), "NIfTI");
    EXPECT_STREQ(format_name(ImageFormat::Nrrd), "NRRD");
    EXPECT_STREQ(format_name(ImageFormat::MetaImage), "MetaImage");
    EXPECT_STREQ(format_name(ImageFormat::Vti), "VTK image data");
    EXPECT_STREQ(format_name(ImageFormat::Stack), "image stack");
    EXPECT_STREQ(format_name(ImageFormat::Unknown), "unknown");
}
