// Real files from Debian packages. The expected values were obtained independently with
// nibabel 5.0 (python3-nibabel) and numpy, e.g.
//   python3 -c "import nibabel as nib; i = nib.load(f); print(i.shape, i.affine, ...)"
// and are hard-coded here; NIfTI affines are RAS and appear below converted to LPS (rows 0
// and 1 negated).
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "loaders/image_io.h"
#include "plugin/base/error.h"
#include "tests/test_util.h"

using namespace mvr;
namespace mt = mvr::testing;

namespace {

const char* kNibabel = "python3-nibabel";
const char* kItk = "insighttoolkit5-examples";

void expect_matrix(const Grid& g, const double (&want)[3][4], double tol) {
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c)
            EXPECT_NEAR(g.index_to_world(r, c), want[r][c], tol)
                << "element (" << r << ", " << c << ") of " << g.index_to_world.str();
}

bool has_note(const LoadedImage& li, const std::string& part) {
    for (const auto& n : li.notes)
        if (n.find(part) != std::string::npos) return true;
    return false;
}

double sum(const Grid& g) {
    double s = 0;
    for (size_t v = 0; v < g.voxel_count(); ++v) s += g.stored(v);
    return s;
}

std::string notes(const LoadedImage& li) {
    std::string s;
    for (const auto& n : li.notes) s += n + "; ";
    return s;
}

}  // namespace

TEST(RealNifti, AnatomicalBigEndian) {
    std::string path = mt::nibabel_data("anatomical.nii");
    if (!mt::require_file(path, kNibabel)) return;
    LoadedImage li = load_image(path);
    const Grid& g = li.grid;
    EXPECT_EQ(li.format, ImageFormat::Nifti);
    EXPECT_EQ(g.dims, (std::array<int, 3>{33, 41, 25}));
    EXPECT_EQ(g.type, ScalarType::Int16);  // >i2: stored big-endian
    // nibabel affine (RAS) [[-2,0,0,32],[0,2,0,-40],[0,0,2,-16]]; sform code 2.
    const double lps[3][4] = {{2, 0, 0, -32}, {0, -2, 0, 40}, {0, 0, 2, -16}};
    expect_matrix(g, lps, 1e-9);
    EXPECT_TRUE(has_note(li, "sform used")) << notes(li);
    EXPECT_TRUE(has_note(li, "byte-swapped")) << notes(li);
    EXPECT_EQ(g.stored(g.index(0, 0, 0)), 10712);
    EXPECT_EQ(g.stored(g.index(16, 20, 12)), 11881);
    EXPECT_EQ(g.stored(g.index(32, 40, 24)), 2971);
    EXPECT_EQ(g.stored(g.index(3, 5, 2)), 10098);
    EXPECT_EQ(sum(g), 284166082.0);
    // scl_slope is NaN in the file: no rescale.
    EXPECT_EQ(g.rescale_slope, 1.0);
    EXPECT_EQ(g.rescale_intercept, 0.0);
}

TEST(RealNifti, Nifti2FourD) {
    std::string path = mt::nibabel_data("example_nifti2.nii.gz");
    if (!mt::require_file(path, kNibabel)) return;
    LoadedImage li = load_image(path);
    const Grid& g = li.grid;
    EXPECT_EQ(g.dims, (std::array<int, 3>{32, 20, 12}));  // shape (32, 20, 12, 2)
    EXPECT_EQ(g.type, ScalarType::Int16);
    ASSERT_FALSE(li.notes.empty());
    EXPECT_EQ(li.notes[0], "NIfTI-2");
    EXPECT_TRUE(has_note(li, "first volume")) << notes(li);
    EXPECT_TRUE(has_note(li, "sform used")) << notes(li);
    // RAS [[-2,0,0,117.8551025390625],[0,1.9737114906311035,-0.35552823543548584,
    //       -35.72294235229492],[0,0.3232076168060303,2.171081781387329,-7.248798370361328]]
    const double lps[3][4] = {{2, 0, 0, -117.8551025390625},
                              {0, -1.9737114906311035, 0.35552823543548584, 35.72294235229492},
                              {0, 0.3232076168060303, 2.171081781387329, -7.248798370361328}};
    expect_matrix(g, lps, 1e-9);
    // Volume 0 values (volume 1 differs: 420, 420, 462 at the same voxels).
    EXPECT_EQ(g.stored(g.index(0, 8, 0)), 413);
    EXPECT_EQ(g.stored(g.index(10, 10, 5)), 414);
    EXPECT_EQ(g.stored(g.index(20, 15, 8)), 465);
    EXPECT_EQ(g.stored(g.index(31, 19, 11)), 484);
    EXPECT_EQ(sum(g), 3461748.0);  // volume 1 sums to 3465054
}

TEST(RealNifti, Example4dFirstVolume) {
    std::string path = mt::nibabel_data("example4d.nii.gz");
    if (!mt::require_file(path, kNibabel)) return;
    LoadedImage li = load_image(path);
    const Grid& g = li.grid;
    EXPECT_EQ(g.dims, (std::array<int, 3>{128, 96, 24}));  // shape (128, 96, 24, 2)
    EXPECT_EQ(li.notes[0], "NIfTI-1");
    EXPECT_TRUE(has_note(li, "first volume")) << notes(li);
    EXPECT_EQ(g.stored(g.index(64, 48, 12)), 265);  // volume 1: 266
    EXPECT_EQ(sum(g), 50994397.0);                  // volume 1: 50990959
    const double lps[3][4] = {{2, 0, 0, -117.8551025390625},
                              {0, -1.9737114906311035, 0.35552823543548584, 35.72294235229492},
                              {0, 0.3232076168060303, 2.171081781387329, -7.248798370361328}};
    expect_matrix(g, lps, 1e-9);
}

TEST(RealNifti, StandardUInt8) {
    std::string path = mt::nibabel_data("standard.nii.gz");
    if (!mt::require_file(path, kNibabel)) return;
    LoadedImage li = load_image(path);
    const Grid& g = li.grid;
    EXPECT_EQ(g.dims, (std::array<int, 3>{4, 5, 7}));
    EXPECT_EQ(g.type, ScalarType::UInt8);
    // sform code 2, qform code 0; RAS diag(1, 3, 2), origin 0.
    const double lps[3][4] = {{-1, 0, 0, 0}, {0, -3, 0, 0}, {0, 0, 2, 0}};
    expect_matrix(g, lps, 1e-12);
    EXPECT_EQ(g.stored(g.index(0, 0, 1)), 255);
    EXPECT_EQ(g.stored(g.index(0, 1, 4)), 255);
    EXPECT_EQ(g.stored(g.index(3, 4, 6)), 255);
    EXPECT_EQ(g.stored(g.index(2, 2, 3)), 0);
    EXPECT_EQ(sum(g), 7650.0);  // 30 voxels of 255
}

TEST(RealNifti, KmeansImageAndLabelMap) {
    std::string img_path = mt::itk_data("KmeansTest_T1UCharRaw.nii.gz");
    std::string lab_path = mt::itk_data("KmeansTest_T1KmeansPrelimSegmentation.nii.gz");
    if (!mt::require_file(img_path, kItk) || !mt::require_file(lab_path, kItk)) return;
    LoadedImage img = load_image(img_path);
    LoadedImage lab = load_image(lab_path);
    EXPECT_EQ(img.grid.dims, (std::array<int, 3>{128, 128, 62}));
    // Despite its name the image is stored as int16 (datatype 4).
    EXPECT_EQ(img.grid.type, ScalarType::Int16);
    EXPECT_EQ(lab.grid.type, ScalarType::UInt8);
    EXPECT_TRUE(same_geometry(img.grid, lab.grid));
    // sform code 1 (wins over qform code 2): RAS [[-2,0,0,0],[0,0,3,-254],[0,2,0,0]].
    const double lps[3][4] = {{2, 0, 0, 0}, {0, 0, -3, 254}, {0, 2, 0, 0}};
    expect_matrix(img.grid, lps, 1e-9);
    EXPECT_TRUE(has_note(img, "sform used (sform code 1, qform code 2)")) << notes(img);
    EXPECT_EQ(img.grid.stored(img.grid.index(64, 64, 31)), 97);
    EXPECT_EQ(img.grid.stored(img.grid.index(40, 70, 20)), 101);
    EXPECT_EQ(sum(img.grid), 19533798.0);

    // Label values present and their voxel counts.
    std::map<int, size_t> counts;
    for (size_t v = 0; v < lab.grid.voxel_count(); ++v)
        ++counts[static_cast<int>(lab.grid.stored(v))];
    std::map<int, size_t> want = {{0, 126},   {1, 729202}, {2, 114711}, {3, 43423},
                                  {4, 24061}, {5, 57084},  {6, 47201}};
    EXPECT_EQ(counts, want);
    EXPECT_EQ(lab.grid.stored(lab.grid.index(64, 64, 31)), 6);
}

TEST(RealMetaImage, Border20MhdEqualsNhdr) {
    std::string mhd = mt::itk_data("BrainProtonDensitySliceBorder20.mhd");
    std::string nhdr = mt::itk_data("BrainProtonDensitySliceBorder20.nhdr");
    if (!mt::require_file(mhd, kItk) || !mt::require_file(nhdr, kItk)) return;
    LoadedImage a = load_image(mhd);
    LoadedImage b = load_image(nhdr);
    EXPECT_EQ(a.format, ImageFormat::MetaImage);
    EXPECT_EQ(b.format, ImageFormat::Nrrd);
    EXPECT_EQ(a.grid.dims, (std::array<int, 3>{221, 257, 1}));
    EXPECT_EQ(a.grid.type, ScalarType::UInt8);
    EXPECT_TRUE(same_geometry(a.grid, b.grid, 1e-9));
    EXPECT_EQ(*a.grid.data, *b.grid.data);
    const double identity[3][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}};
    expect_matrix(a.grid, identity, 0);
    // numpy on the .raw: sum 4861905, row 128 column 110 = 203, row 100 column 50 = 187.
    EXPECT_EQ(sum(a.grid), 4861905.0);
    EXPECT_EQ(a.grid.stored(a.grid.index(110, 128, 0)), 203);
    EXPECT_EQ(a.grid.stored(a.grid.index(50, 100, 0)), 187);
}

TEST(RealMetaImage, DirectionPlus30MhdEqualsNhdr) {
    // This pair settles the TransformMatrix element order: the .nhdr lists the axis vectors
    // (0.866025,0.5) (-0.5,0.866025); the .mhd says "0.8660254 0.5 -0.5 0.8660254".
    std::string mhd = mt::itk_data("BrainProtonDensitySliceBorder20DirectionPlus30.mhd");
    std::string nhdr = mt::itk_data("BrainProtonDensitySliceBorder20DirectionPlus30.nhdr");
    if (!mt::require_file(mhd, kItk) || !mt::require_file(nhdr, kItk)) return;
    LoadedImage a = load_image(mhd);
    LoadedImage b = load_image(nhdr);
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c)
            EXPECT_NEAR(a.grid.index_to_world(r, c), b.grid.index_to_world(r, c), 1e-6)
                << "(" << r << ", " << c << ")\n mhd " << a.grid.index_to_world.str() << "\nnhdr "
                << b.grid.index_to_world.str();
    // Axis 0 points along (cos 30, sin 30): a +30 degree rotation, not the identity.
    const double want[3][4] = {{0.8660254, -0.5, 0, 0}, {0.5, 0.8660254, 0, 0}, {0, 0, 1, 0}};
    expect_matrix(a.grid, want, 1e-6);
    // The .mhd reads the compressed Border20.zraw, the .nhdr the uncompressed .raw.
    EXPECT_EQ(*a.grid.data, *b.grid.data);
}

TEST(RealMetaImage, ZrawEqualsRaw) {
    // Border20.mhd (raw) vs DirectionMinus30.mhd, whose data file is Border20.zraw; and the
    // Shifted13x17yDirectionPlus30 pair (.nhdr with .raw, .mhd with .zraw).
    std::string raw = mt::itk_data("BrainProtonDensitySliceBorder20.mhd");
    std::string zraw = mt::itk_data("BrainProtonDensitySliceBorder20DirectionMinus30.mhd");
    std::string s_raw = mt::itk_data("BrainProtonDensitySliceShifted13x17yDirectionPlus30.nhdr");
    std::string s_zraw = mt::itk_data("BrainProtonDensitySliceShifted13x17yDirectionPlus30.mhd");
    for (const auto& p : {raw, zraw, s_raw, s_zraw})
        if (!mt::require_file(p, kItk)) return;
    EXPECT_EQ(*load_image(raw).grid.data, *load_image(zraw).grid.data);
    LoadedImage a = load_image(s_raw), b = load_image(s_zraw);
    EXPECT_EQ(*a.grid.data, *b.grid.data);
    EXPECT_TRUE(same_geometry(a.grid, b.grid, 1e-5));
}

TEST(RealMetaImage, ThreeSlicesMha) {
    std::string path = mt::itk_data("BrainProtonDensity3Slices.mha");
    if (!mt::require_file(path, kItk)) return;
    LoadedImage li = load_image(path);
    EXPECT_EQ(li.grid.dims, (std::array<int, 3>{181, 217, 3}));
    EXPECT_EQ(li.grid.type, ScalarType::UInt8);
    EXPECT_EQ(sum(li.grid), 14725708.0);
    EXPECT_EQ(li.grid.stored(li.grid.index(90, 100, 1)), 230);
    const double identity[3][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}};
    expect_matrix(li.grid, identity, 0);
}
