// NRRD header features, on small hand-written files.
#include <gtest/gtest.h>

#include <cstring>
#include <string>

#include "loaders/image_io.h"
#include "plugin/base/error.h"
#include "tests/test_util.h"

using namespace mvr;
namespace mt = mvr::testing;

namespace {

std::string bytes_of(const std::vector<uint8_t>& v) { return std::string(v.begin(), v.end()); }

// An attached NRRD: header lines, blank line, data.
std::string write_nrrd(const std::string& dir, const std::string& name, const std::string& header,
                       const std::string& data) {
    std::string path = dir + "/" + name;
    mt::write_text(path, "NRRD0004\n" + header + "\n" + data);
    return path;
}

bool has_note(const LoadedImage& li, const std::string& part) {
    for (const auto& n : li.notes)
        if (n.find(part) != std::string::npos) return true;
    return false;
}

const char* kGeom3 =
    "dimension: 3\nsizes: 2 2 1\nspace: left-posterior-superior\n"
    "space directions: (1,0,0) (0,1,0) (0,0,1)\nkinds: domain domain domain\n"
    "endian: little\nencoding: raw\n";

}  // namespace

TEST(Nrrd, TypeSpellings) {
    std::string dir = mt::temp_dir("nrrd_types");
    struct T {
        const char* spelling;
        ScalarType type;
    } cases[] = {{"uchar", ScalarType::UInt8},
                 {"unsigned char", ScalarType::UInt8},
                 {"uint8_t", ScalarType::UInt8},
                 {"signed char", ScalarType::Int8},
                 {"int8", ScalarType::Int8},
                 {"short", ScalarType::Int16},
                 {"signed short", ScalarType::Int16},
                 {"short int", ScalarType::Int16},
                 {"int16", ScalarType::Int16},
                 {"ushort", ScalarType::UInt16},
                 {"unsigned short int", ScalarType::UInt16},
                 {"uint16", ScalarType::UInt16},
                 {"int", ScalarType::Int32},
                 {"signed int", ScalarType::Int32},
                 {"uint", ScalarType::UInt32},
                 {"unsigned int", ScalarType::UInt32},
                 {"float", ScalarType::Float32},
                 {"double", ScalarType::Float64}};
    int n = 0;
    for (const T& c : cases) {
        size_t size = scalar_size(c.type);
        std::string data(4 * size, '\0');
        data[0] = 5;  // little-endian 5 in the first voxel
        std::string header = std::string("type: ") + c.spelling + "\n" + kGeom3;
        if (c.type == ScalarType::Float32) {
            float f = 5;
            std::memcpy(&data[0], &f, 4);
        } else if (c.type == ScalarType::Float64) {
            double d = 5;
            std::memcpy(&data[0], &d, 8);
        }
        std::string path = write_nrrd(dir, "t" + std::to_string(n++) + ".nrrd", header, data);
        LoadedImage li = load_image(path);
        EXPECT_EQ(li.grid.type, c.type) << c.spelling;
        EXPECT_EQ(li.grid.stored(0), 5.0) << c.spelling;
    }
    std::string path =
        write_nrrd(dir, "bad.nrrd", std::string("type: int64\n") + kGeom3, std::string(32, '\0'));
    try {
        load_image(path);
        FAIL() << "int64 accepted";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("bad.nrrd:2: unsupported NRRD type \"int64\""),
                  std::string::npos)
            << e.what();
    }
}

TEST(Nrrd, SpacesConvertToLps) {
    std::string dir = mt::temp_dir("nrrd_spaces");
    const std::string body =
        "type: uchar\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n"
        "space directions: (1,2,3) (4,5,6) (7,8,10)\nspace origin: (10,20,30)\n";
    struct S {
        const char* space;
        double fx, fy;
        bool note;
    } cases[] = {{"left-posterior-superior", 1, 1, false},
                 {"LPS", 1, 1, false},
                 {"right-anterior-superior", -1, -1, false},
                 {"RAS", -1, -1, false},
                 {"left-anterior-superior", 1, -1, false},
                 {"scanner-xyz", 1, 1, true},
                 {"3D-right-handed", 1, 1, true}};
    int n = 0;
    for (const S& c : cases) {
        std::string path = write_nrrd(dir, "s" + std::to_string(n++) + ".nrrd",
                                      std::string("space: ") + c.space + "\n" + body, "x");
        LoadedImage li = load_image(path);
        const Mat4& m = li.grid.index_to_world;
        EXPECT_EQ(m(0, 0), 1 * c.fx) << c.space;
        EXPECT_EQ(m(1, 0), 2 * c.fy) << c.space;
        EXPECT_EQ(m(2, 0), 3) << c.space;
        EXPECT_EQ(m(0, 2), 7 * c.fx) << c.space;
        EXPECT_EQ(m(1, 1), 5 * c.fy) << c.space;
        EXPECT_EQ(m(0, 3), 10 * c.fx) << c.space;
        EXPECT_EQ(m(1, 3), 20 * c.fy) << c.space;
        EXPECT_EQ(m(2, 3), 30) << c.space;
        EXPECT_EQ(has_note(li, "treated as LPS"), c.note) << c.space;
    }
}

TEST(Nrrd, TwoDimensionalGetsOrthogonalUnitAxis) {
    std::string dir = mt::temp_dir("nrrd_2d");
    std::string path =
        write_nrrd(dir, "flat.nrrd",
                   "type: uint8\ndimension: 2\nsizes: 3 2\nspace: LPS\nspace directions: (0,2,0) "
                   "(0,0,3)\nspace origin: (1,2,3)\nencoding: raw\n",
                   "abcdef");
    LoadedImage li = load_image(path);
    EXPECT_EQ(li.grid.dims, (std::array<int, 3>{3, 2, 1}));
    const Mat4& m = li.grid.index_to_world;
    EXPECT_EQ(m(0, 2), 1);  // normalised (0,2,0) x (0,0,3)
    EXPECT_EQ(m(1, 2), 0);
    EXPECT_EQ(m(2, 2), 0);
    EXPECT_EQ(m(1, 0), 2);
    EXPECT_EQ(m(2, 1), 3);
    EXPECT_EQ(li.grid.stored(li.grid.index(2, 1, 0)), 'f');
}

TEST(Nrrd, SpacingsWithoutSpace) {
    std::string dir = mt::temp_dir("nrrd_spacings");
    std::string path = write_nrrd(dir, "s.nrrd",
                                  "type: short\ndimension: 3\nsizes: 1 1 2\nspacings: 0.5 0.25 4\n"
                                  "endian: big\nencoding: raw\n",
                                  std::string("\x01\x02\xff\xfe", 4));
    LoadedImage li = load_image(path);
    Vec3 s = li.grid.spacing();
    EXPECT_EQ(s.x, 0.5);
    EXPECT_EQ(s.y, 0.25);
    EXPECT_EQ(s.z, 4);
    EXPECT_EQ(li.grid.stored(0), 0x0102);  // big-endian
    EXPECT_EQ(li.grid.stored(1), -2);
    EXPECT_TRUE(has_note(li, "spacings used"));
}

TEST(Nrrd, TextEncoding) {
    std::string dir = mt::temp_dir("nrrd_text");
    std::string path =
        write_nrrd(dir, "t.nrrd", "type: float\ndimension: 3\nsizes: 2 2 1\nencoding: ascii\n",
                   "1.5 -2\n3e2,\t4\n");
    LoadedImage li = load_image(path);
    EXPECT_EQ(li.grid.stored(0), 1.5);
    EXPECT_EQ(li.grid.stored(1), -2);
    EXPECT_EQ(li.grid.stored(2), 300);
    EXPECT_EQ(li.grid.stored(3), 4);
    std::string bad = write_nrrd(
        dir, "few.nrrd", "type: uchar\ndimension: 3\nsizes: 2 2 1\nencoding: text\n", "1 2 3");
    try {
        load_image(bad);
        FAIL();
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("few.nrrd: truncated voxel data: expected 4 values, "
                                             "found 3"),
                  std::string::npos)
            << e.what();
    }
    std::string range = write_nrrd(
        dir, "range.nrrd", "type: uchar\ndimension: 3\nsizes: 1 1 1\nencoding: text\n", "300");
    EXPECT_THROW(load_image(range), Error);
}

TEST(Nrrd, DetachedWithLineAndByteSkip) {
    std::string dir = mt::temp_dir("nrrd_skip");
    mt::write_text(dir + "/data.bin", "first line\nsecond\nXYZ\x07\x08\x09\x0a");
    mt::write_text(dir + "/h.nhdr",
                   "NRRD0005\n# comment\ntype: uchar\ndimension: 3\nsizes: 2 2 1\n"
                   "encoding: raw\nline skip: 2\nbyte skip: 3\ndata file: data.bin\n");
    LoadedImage li = load_image(dir + "/h.nhdr");
    EXPECT_EQ(bytes_of(*li.grid.data), "\x07\x08\x09\x0a");
    // byte skip -1: the data are the last bytes.
    mt::write_text(dir + "/h2.nhdr",
                   "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 1 1 2\nencoding: raw\n"
                   "byte skip: -1\ndatafile: data.bin\n");
    EXPECT_EQ(bytes_of(*load_image(dir + "/h2.nhdr").grid.data), "\x09\x0a");
}

TEST(Nrrd, DataFileListAndPattern) {
    std::string dir = mt::temp_dir("nrrd_list");
    mt::write_text(dir + "/s1.raw", "ab");
    mt::write_text(dir + "/s2.raw", "cd");
    mt::write_text(dir + "/s3.raw", "ef");
    mt::write_text(dir + "/list.nhdr",
                   "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 1 3\nencoding: raw\n"
                   "data file: LIST\ns1.raw\ns2.raw\ns3.raw\n");
    EXPECT_EQ(bytes_of(*load_image(dir + "/list.nhdr").grid.data), "abcdef");
    mt::write_text(dir + "/pat.nhdr",
                   "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 1 2\nencoding: raw\n"
                   "data file: s%d.raw 3 2 -1\n");
    EXPECT_EQ(bytes_of(*load_image(dir + "/pat.nhdr").grid.data), "efcd");
}

TEST(Nrrd, DetachedWrittenByUs) {
    Grid g;
    g.dims = {3, 2, 2};
    g.type = ScalarType::UInt16;
    g.allocate();
    for (size_t v = 0; v < g.voxel_count(); ++v) g.set_stored(v, 1000 + v);
    std::string dir = mt::temp_dir("nrrd_detached");
    SaveOptions so;
    so.compress = false;
    save_image(g, dir + "/img.nhdr", so);
    std::string header = mt::read_text(dir + "/img.nhdr");
    EXPECT_NE(header.find("data file: img.raw\n"), std::string::npos) << header;
    EXPECT_EQ(mt::read_text(dir + "/img.raw").size(), 24u);
    so.compress = true;
    save_image(g, dir + "/imgz.nhdr", so);
    EXPECT_NE(mt::read_text(dir + "/imgz.nhdr").find("data file: imgz.raw.gz\n"),
              std::string::npos);
    EXPECT_EQ(*load_image(dir + "/imgz.nhdr").grid.data, *g.data);
}

TEST(Nrrd, TimeAxisLoadsFirstVolume) {
    std::string dir = mt::temp_dir("nrrd_time");
    std::string path = write_nrrd(
        dir, "t.nrrd",
        "type: uchar\ndimension: 4\nsizes: 2 1 1 3\nspace: LPS\n"
        "space directions: (1,0,0) (0,1,0) (0,0,1) none\nkinds: domain domain domain time\n"
        "encoding: raw\n",
        "abcdef");
    LoadedImage li = load_image(path);
    EXPECT_EQ(li.grid.dims, (std::array<int, 3>{2, 1, 1}));
    EXPECT_EQ(bytes_of(*li.grid.data), "ab");
    EXPECT_TRUE(has_note(li, "first volume"));
}

TEST(Nrrd, VectorImageIsAClearError) {
    std::string dir = mt::temp_dir("nrrd_vector");
    std::string path = write_nrrd(
        dir, "rgb.nrrd",
        "type: uchar\ndimension: 4\nsizes: 3 1 1 1\nspace: LPS\n"
        "space directions: none (1,0,0) (0,1,0) (0,0,1)\nkinds: RGB-color domain domain domain\n"
        "encoding: raw\n",
        "abc");
    try {
        load_image(path);
        FAIL();
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("rgb.nrrd"), std::string::npos);
        EXPECT_NE(std::string(e.what()).find("3 values per voxel"), std::string::npos) << e.what();
    }
}

TEST(Nrrd, SlicerSegmentationLayersMerge) {
    // Two layers (axis 0, kind list), as Slicer writes overlapping segments: layer 0 holds
    // "bone" (1) and "muscle" (2), layer 1 holds "tumour" (1 again, so it is renumbered).
    std::string dir = mt::temp_dir("nrrd_seg4d");
    std::string header =
        "type: unsigned char\ndimension: 4\nspace: left-posterior-superior\n"
        "sizes: 2 4 1 1\nspace directions: none (2,0,0) (0,2,0) (0,0,2)\n"
        "kinds: list domain domain domain\nencoding: raw\nspace origin: (5,6,7)\n"
        "Segment0_ID:=Segment_1\nSegment0_Name:=bone\nSegment0_Color:=1 0.5 0\n"
        "Segment0_LabelValue:=1\nSegment0_Layer:=0\nSegment0_Extent:=0 3 0 0 0 0\n"
        "Segment1_ID:=Segment_2\nSegment1_Name:=muscle\nSegment1_Color:=0 1 0\n"
        "Segment1_LabelValue:=2\nSegment1_Layer:=0\n"
        "Segment2_ID:=Segment_3\nSegment2_Name:=tumour\nSegment2_Color:=0 0 1\n"
        "Segment2_LabelValue:=1\nSegment2_Layer:=1\n";
    // Voxel:        0       1        2        3
    // (layer0, layer1): (1,0)   (2,1)    (0,1)    (0,0)
    std::string data("\x01\x00\x02\x01\x00\x01\x00\x00", 8);
    std::string path = write_nrrd(dir, "seg.seg.nrrd", header, data);
    LoadedImage li = load_image(path);
    ASSERT_EQ(li.grid.dims, (std::array<int, 3>{4, 1, 1}));
    ASSERT_EQ(li.segments.size(), 3u);
    EXPECT_EQ(li.segments[0].name, "bone");
    EXPECT_EQ(li.segments[0].value, 1);
    EXPECT_EQ(li.segments[1].value, 2);
    EXPECT_EQ(li.segments[2].name, "tumour");
    EXPECT_EQ(li.segments[2].value, 3);  // renumbered: 1 is bone's
    EXPECT_DOUBLE_EQ(li.segments[0].color[1], 0.5);
    EXPECT_EQ(li.grid.stored(0), 1);
    EXPECT_EQ(li.grid.stored(1), 3);  // muscle and tumour overlap: the later layer wins
    EXPECT_EQ(li.grid.stored(2), 3);
    EXPECT_EQ(li.grid.stored(3), 0);
    EXPECT_TRUE(has_note(li, "1 voxels overlapped"));
    EXPECT_EQ(li.grid.index_to_world(0, 0), 2);
    EXPECT_EQ(li.grid.index_to_world(2, 3), 7);
}

TEST(Nrrd, SlicerSingleLayerSegmentation) {
    std::string dir = mt::temp_dir("nrrd_seg3d");
    std::string header =
        "type: short\ndimension: 3\nspace: RAS\nsizes: 3 1 1\n"
        "space directions: (1,0,0) (0,1,0) (0,0,1)\nendian: little\nencoding: raw\n"
        "Segment0_Name:=a\\nb\nSegment0_LabelValue:=300\nSegment0_Layer:=0\n";
    std::string data("\x00\x00\x2c\x01\x00\x00", 6);
    LoadedImage li = load_image(write_nrrd(dir, "s.seg.nrrd", header, data));
    ASSERT_EQ(li.segments.size(), 1u);
    EXPECT_EQ(li.segments[0].name, "a\nb");  // NRRD's \n escape
    EXPECT_EQ(li.segments[0].value, 300);
    EXPECT_EQ(li.grid.type, ScalarType::Int16);
    EXPECT_EQ(li.grid.stored(1), 300);
}
