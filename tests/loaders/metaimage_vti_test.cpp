// MetaImage header features and VTK .vti specifics, on small hand-written files.
#include <gtest/gtest.h>

#include <string>

#include "loaders/image_io.h"
#include "plugin/base/error.h"
#include "tests/test_util.h"

using namespace mvr;
namespace mt = mvr::testing;

namespace {

std::string bytes_of(const std::vector<uint8_t>& v) { return std::string(v.begin(), v.end()); }

bool has_note(const LoadedImage& li, const std::string& part) {
    for (const auto& n : li.notes)
        if (n.find(part) != std::string::npos) return true;
    return false;
}

std::string error_of(const std::string& path) {
    try {
        load_image(path);
    } catch (const Error& e) {
        return e.what();
    }
    return "(no error)";
}

}  // namespace

TEST(MetaImage, ByteOrderHeaderSizeAndSynonyms) {
    std::string dir = mt::temp_dir("mha_fields");
    // Big-endian shorts after a 5-byte header in the data file; Position/Orientation are
    // synonyms of Offset/TransformMatrix.
    mt::write_text(dir + "/d.raw", std::string("HEAD!\x01\x02\xff\xfe", 9));
    mt::write_text(dir + "/a.mhd",
                   "ObjectType = Image\nNDims = 3\nDimSize = 2 1 1\nElementType = MET_SHORT\n"
                   "ElementByteOrderMSB = True\nHeaderSize = 5\nPosition = 1 2 3\n"
                   "Orientation = 0 1 0 -1 0 0 0 0 1\nElementSpacing = 2 3 4\n"
                   "CenterOfRotation = 9 9 9\nAnatomicalOrientation = RAI\n"
                   "ElementDataFile = d.raw\n");
    LoadedImage li = load_image(dir + "/a.mhd");
    EXPECT_EQ(li.grid.type, ScalarType::Int16);
    EXPECT_EQ(li.grid.stored(0), 0x0102);
    EXPECT_EQ(li.grid.stored(1), -2);
    const Mat4& m = li.grid.index_to_world;
    // Axis 0 = (0, 1, 0) * 2, axis 1 = (-1, 0, 0) * 3.
    EXPECT_EQ(m(1, 0), 2);
    EXPECT_EQ(m(0, 0), 0);
    EXPECT_EQ(m(0, 1), -3);
    EXPECT_EQ(m(2, 2), 4);
    EXPECT_EQ(m(0, 3), 1);
    EXPECT_EQ(m(2, 3), 3);
    EXPECT_TRUE(has_note(li, "AnatomicalOrientation RAI"));
    // HeaderSize -1: data at the end of the file.
    mt::write_text(dir + "/b.mhd",
                   "NDims = 2\nDimSize = 2 1\nElementType = MET_UCHAR\nHeaderSize = -1\n"
                   "ElementDataFile = d.raw\n");
    EXPECT_EQ(bytes_of(*load_image(dir + "/b.mhd").grid.data), "\xff\xfe");
}

TEST(MetaImage, AsciiAndList) {
    std::string dir = mt::temp_dir("mha_ascii");
    mt::write_text(dir + "/t.mha",
                   "NDims = 3\nDimSize = 2 1 2\nElementType = MET_FLOAT\nBinaryData = False\n"
                   "ElementDataFile = LOCAL\n1.5 2\n-3 4e1\n");
    Grid g = load_image(dir + "/t.mha").grid;
    EXPECT_EQ(g.stored(0), 1.5);
    EXPECT_EQ(g.stored(3), 40);
    mt::write_text(dir + "/s0.raw", "ab");
    mt::write_text(dir + "/s1.raw", "cd");
    mt::write_text(dir + "/l.mhd",
                   "NDims = 3\nDimSize = 2 1 2\nElementType = MET_UCHAR\n"
                   "ElementDataFile = LIST\ns0.raw\ns1.raw\n");
    EXPECT_EQ(bytes_of(*load_image(dir + "/l.mhd").grid.data), "abcd");
    mt::write_text(dir + "/p.mhd",
                   "NDims = 3\nDimSize = 2 1 2\nElementType = MET_UCHAR\n"
                   "ElementDataFile = s%d.raw 0 1 1\n");
    EXPECT_EQ(bytes_of(*load_image(dir + "/p.mhd").grid.data), "abcd");
}

TEST(MetaImage, ClearErrors) {
    std::string dir = mt::temp_dir("mha_errors");
    mt::write_text(dir + "/rgb.mha",
                   "NDims = 2\nDimSize = 1 1\nElementType = MET_UCHAR\n"
                   "ElementNumberOfChannels = 3\nElementDataFile = LOCAL\nabc");
    EXPECT_NE(error_of(dir + "/rgb.mha").find("rgb.mha:4: ElementNumberOfChannels 3"),
              std::string::npos)
        << error_of(dir + "/rgb.mha");
    mt::write_text(dir + "/4d.mha",
                   "NDims = 4\nDimSize = 1 1 1 1\nElementType = MET_UCHAR\n"
                   "ElementDataFile = LOCAL\na");
    EXPECT_NE(error_of(dir + "/4d.mha").find("NDims 4 not supported"), std::string::npos);
    mt::write_text(dir + "/dims.mha",
                   "NDims = 3\nDimSize = 2 1\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n");
    EXPECT_NE(error_of(dir + "/dims.mha").find("DimSize has 2 values, expected 3"),
              std::string::npos);
    mt::write_text(
        dir + "/zero.mha",
        "NDims = 3\nDimSize = 2 0 1\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n");
    EXPECT_NE(error_of(dir + "/zero.mha").find("zero.mha:2: invalid DimSize"), std::string::npos);
    mt::write_text(dir + "/huge.mha",
                   "NDims = 3\nDimSize = 100000 100000 100000\nElementType = MET_DOUBLE\n"
                   "ElementDataFile = LOCAL\n");
    EXPECT_NE(error_of(dir + "/huge.mha").find("absurdly large"), std::string::npos);
}

TEST(Vti, ExtentDirectionAndTypeFromAHandWrittenFile) {
    // ASCII VTK XML as other programs write it: the extent starts at (2, 1, 0), so voxel
    // (0, 0, 0) lies at origin + D * (2 * sx, 1 * sy, 0).
    std::string dir = mt::temp_dir("vti_hand");
    std::string path = dir + "/h.vti";
    mt::write_text(path,
                   "<?xml version=\"1.0\"?>\n"
                   "<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\">\n"
                   "  <ImageData WholeExtent=\"2 3 1 2 0 0\" Origin=\"10 20 30\" "
                   "Spacing=\"0.5 2 3\" Direction=\"0 -1 0 1 0 0 0 0 1\">\n"
                   "    <Piece Extent=\"2 3 1 2 0 0\">\n"
                   "      <PointData Scalars=\"s\">\n"
                   "        <DataArray type=\"Int16\" Name=\"s\" format=\"ascii\">\n"
                   "          -5 6 -7 32767\n"
                   "        </DataArray>\n"
                   "      </PointData>\n"
                   "    </Piece>\n"
                   "  </ImageData>\n"
                   "</VTKFile>\n");
    LoadedImage li = load_image(path);
    const Grid& g = li.grid;
    EXPECT_EQ(g.dims, (std::array<int, 3>{2, 2, 1}));
    EXPECT_EQ(g.type, ScalarType::Int16);
    EXPECT_EQ(g.stored(0), -5);
    EXPECT_EQ(g.stored(3), 32767);
    // Direction rows (0 -1 0; 1 0 0; 0 0 1): axis 0 = (0, 1, 0), axis 1 = (-1, 0, 0).
    EXPECT_DOUBLE_EQ(g.index_to_world(1, 0), 0.5);
    EXPECT_DOUBLE_EQ(g.index_to_world(0, 1), -2);
    // origin + 2 * 0.5 * (0,1,0) + 1 * 2 * (-1,0,0) = (8, 21, 30)
    EXPECT_DOUBLE_EQ(g.index_to_world(0, 3), 8);
    EXPECT_DOUBLE_EQ(g.index_to_world(1, 3), 21);
    EXPECT_DOUBLE_EQ(g.index_to_world(2, 3), 30);
    EXPECT_TRUE(has_note(li, "folded into the origin"));
}

TEST(Vti, MultiComponentIsAClearError) {
    std::string dir = mt::temp_dir("vti_rgb");
    std::string path = dir + "/rgb.vti";
    mt::write_text(path,
                   "<?xml version=\"1.0\"?>\n"
                   "<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\">\n"
                   "  <ImageData WholeExtent=\"0 0 0 0 0 0\" Origin=\"0 0 0\" Spacing=\"1 1 1\">\n"
                   "    <Piece Extent=\"0 0 0 0 0 0\">\n"
                   "      <PointData Scalars=\"c\">\n"
                   "        <DataArray type=\"UInt8\" Name=\"c\" NumberOfComponents=\"3\" "
                   "format=\"ascii\">1 2 3</DataArray>\n"
                   "      </PointData>\n"
                   "    </Piece>\n"
                   "  </ImageData>\n"
                   "</VTKFile>\n");
    std::string e = error_of(path);
    EXPECT_NE(e.find("rgb.vti"), std::string::npos) << e;
    EXPECT_NE(e.find("3 components"), std::string::npos) << e;
}
