// Label description formats (ITK-SNAP, Slicer, FreeSurfer, AAL, index name), TotalSegmentator
// mask folders and class list, terminology codes, and the grouping table.
#include <gtest/gtest.h>

#include <set>

#include "loaders/image_io.h"
#include "loaders/labels/labels.h"
#include "plugin/base/error.h"
#include "tests/test_util.h"

using namespace mvr;
namespace mt = mvr::testing;

namespace {

std::string error_of(const std::function<void()>& f) {
    try {
        f();
    } catch (const Error& e) {
        return e.what();
    }
    return "(no error)";
}

std::string group_of(const std::string& name, const std::string& code = "") {
    LabelInfo L;
    L.value = 1;
    L.name = name;
    L.code = code;
    return group_label(L).group;
}

}  // namespace

TEST(LabelFormats, FreeSurferLut) {
    std::string path = mt::temp_dir("fs") + "/FreeSurferColorLUT.txt";
    mt::write_text(path,
                   "#$Id: FreeSurferColorLUT.txt,v 1.105 2015/07/29 18:26:37 greve Exp $\n"
                   "\n"
                   "#No. Label Name:                            R   G   B   A\n"
                   "\n"
                   "0   Unknown                                 0   0   0   0\n"
                   "2   Left-Cerebral-White-Matter              245 245 245 0\n"
                   "4   Left-Lateral-Ventricle                  120 18  134 0\n"
                   "30  Left-vessel                             160 32  240 0\n"
                   "165 Skull                                   255 165 0   0\n");
    EXPECT_EQ(label_description_format(path), "FreeSurfer colour LUT");
    auto L = load_label_descriptions(path);
    ASSERT_EQ(L.size(), 5u);
    EXPECT_EQ(L[1].value, 2);
    EXPECT_EQ(L[1].name, "Left-Cerebral-White-Matter");
    EXPECT_DOUBLE_EQ(L[1].color[0], 245 / 255.0);
    EXPECT_DOUBLE_EQ(L[1].opacity, 1.0);  // FreeSurfer's A is transparency
    EXPECT_EQ(group_label(L[1]).group, "organs");
    EXPECT_EQ(group_label(L[2]).group, "organs");
    EXPECT_EQ(group_label(L[3]).group, "vessels");
    EXPECT_EQ(group_label(L[4]).group, "bone");
    EXPECT_EQ(group_label(L[0]).group, "skip");
    // A Slicer table keeps its alpha as opacity.
    std::string s = mt::temp_dir("slicer") + "/c.ctbl";
    mt::write_text(s, "0 Background 0 0 0 0\n1 muscle 192 104 88 255\n2 bone 241 214 145 128\n");
    EXPECT_EQ(label_description_format(s), "3D Slicer colour table");
    auto S = load_label_descriptions(s);
    EXPECT_DOUBLE_EQ(S[2].opacity, 128 / 255.0);
    EXPECT_EQ(group_label(S[1]).group, "muscle");
    EXPECT_EQ(group_label(S[2]).group, "bone");
}

TEST(LabelFormats, AalAndIndexName) {
    std::string dir = mt::temp_dir("aal");
    mt::write_text(dir + "/aal.nii.txt",
                   "1 Precentral_L 2001\n2 Precentral_R 2002\n3 Frontal_Sup_L 2101\n"
                   "21 Olfactory_L 2501\n27 Rectus_L 2701\n91 Cerebelum_Crus1_L 9001\n"
                   "109 Vermis_1_2 9100\n");
    EXPECT_EQ(label_description_format(dir + "/aal.nii.txt"), "index name code (AAL)");
    auto A = load_label_descriptions(dir + "/aal.nii.txt");
    ASSERT_EQ(A.size(), 7u);
    EXPECT_EQ(A[4].name, "Rectus_L");
    EXPECT_EQ(A[4].code, "AAL:2701");
    // Every AAL region is part of the brain: organs (gyrus rectus is no rectus muscle).
    for (const auto& l : A) EXPECT_EQ(group_label(l).group, "organs") << l.name;
    mt::write_text(dir + "/plain.txt", "# value name\n1 liver\n2 femur_left\n");
    EXPECT_EQ(label_description_format(dir + "/plain.txt"), "index name");
    auto P = load_label_descriptions(dir + "/plain.txt");
    ASSERT_EQ(P.size(), 2u);
    EXPECT_EQ(P[1].name, "femur_left");
    // Malformed lines: file:line and the shape expected.
    mt::write_text(dir + "/bad1.txt", "1 Precentral_L 2001\n2 Precentral_R\n");
    EXPECT_NE(error_of([&] { load_label_descriptions(dir + "/bad1.txt"); })
                  .find("bad1.txt:2: expected \"index name code\" (AAL), found 2 fields"),
              std::string::npos);
    mt::write_text(dir + "/bad2.txt", "1 Precentral_L x\n");
    EXPECT_NE(error_of([&] { load_label_descriptions(dir + "/bad2.txt"); })
                  .find("bad2.txt:1: not a label description line"),
              std::string::npos)
        << error_of([&] { load_label_descriptions(dir + "/bad2.txt"); });
    mt::write_text(dir + "/bad3.txt", "1 liver\n1 spleen\n");
    EXPECT_NE(error_of([&] { load_label_descriptions(dir + "/bad3.txt"); })
                  .find("bad3.txt:2: label value 1 listed twice"),
              std::string::npos);
    mt::write_text(dir + "/bad4.txt", "# c\n1 liver\nx spleen\n");
    EXPECT_NE(error_of([&] { load_label_descriptions(dir + "/bad4.txt"); })
                  .find("bad4.txt:3: bad label index x"),
              std::string::npos);
}

TEST(LabelFormats, ItkSnapTextRoundTripsOnceZero) {
    // What mvr writes (the phantom's *_labels.txt) it reads back: label 0 once.
    std::vector<LabelInfo> in = {{0, "background", {0, 0, 0}, 0, false},
                                 {11, "gluteus \"max\"", {0.5, 0.2, 0.1}, 1, true},
                                 {31, "hip_bone_left", {1, 1, 0.8}, 0.5, false}};
    std::string path = mt::temp_dir("itk_rt") + "/labels.txt";
    mt::write_text(path, itksnap_label_text(in));
    auto out = load_label_descriptions(path);
    ASSERT_EQ(out.size(), 3u);
    EXPECT_EQ(out[0].value, 0);
    EXPECT_EQ(out[0].name, "Clear Label");
    EXPECT_EQ(out[1].name, "gluteus \"max\"");
    EXPECT_NEAR(out[1].color[0], 0.5, 0.5 / 255);
    EXPECT_EQ(out[2].value, 31);
    EXPECT_DOUBLE_EQ(out[2].opacity, 0.5);
    EXPECT_FALSE(out[2].visible);
    EXPECT_EQ(label_description_format(path), "ITK-SNAP label description");
}

TEST(LabelGroups, EveryTotalSegmentatorClassIsInTheTable) {
    const auto& c = totalseg_total_classes();
    ASSERT_EQ(c.size(), 117u);
    EXPECT_EQ(c[0], "spleen");
    EXPECT_EQ(c[24], "sacrum");            // 25
    EXPECT_EQ(c[31], "vertebrae_T12");     // 32
    EXPECT_EQ(c[49], "vertebrae_C1");      // 50
    EXPECT_EQ(c[50], "heart");             // 51
    EXPECT_EQ(c[89], "brain");             // 90
    EXPECT_EQ(c[91], "rib_left_1");        // 92
    EXPECT_EQ(c[103], "rib_right_1");      // 104
    EXPECT_EQ(c[116], "costal_cartilages");
    std::set<std::string> unique(c.begin(), c.end());
    EXPECT_EQ(unique.size(), 117u);
    std::map<std::string, int> per_group;
    for (const auto& name : c) {
        LabelInfo L;
        L.name = name;
        LabelAssignment a = group_label(L);
        // Each by its own "name" line, never by a word rule or the fallback.
        EXPECT_EQ(a.why, "name \"" + name + "\"") << name;
        ++per_group[a.group];
    }
    EXPECT_EQ(per_group["muscle"], 10);
    // sacrum + 25 vertebrae, 10 limb and girdle bones, skull, 24 ribs, sternum, cartilages
    EXPECT_EQ(per_group["bone"], 26 + 10 + 1 + 24 + 1 + 1);
    EXPECT_EQ(per_group["vessels"], 16);
    EXPECT_EQ(per_group["lungs"], 6);  // five lobes and the trachea
    EXPECT_EQ(per_group["organs"], 117 - 10 - 63 - 16 - 6);
    EXPECT_EQ(per_group["other"], 0);
    EXPECT_EQ(group_of("liver"), "organs");
    EXPECT_EQ(group_of("femur_left"), "bone");
    EXPECT_EQ(group_of("gluteus_maximus_right"), "muscle");
    EXPECT_EQ(group_of("aorta"), "vessels");
    EXPECT_EQ(group_of("lung_middle_lobe_right"), "lungs");
}

TEST(LabelGroups, CodesNamesWordsAndFallback) {
    // Terminology codes win over the name.
    EXPECT_EQ(group_of("Segment_1", "SCT:272673000"), "bone");
    EXPECT_EQ(group_of("bone", "SCT:71616004"), "muscle");
    EXPECT_EQ(group_of("x", "SCT:29092000"), "vessels");
    EXPECT_EQ(group_of("Urinary Bladder"), "organs");   // case and separators
    EXPECT_EQ(group_of("Left femur"), "bone");          // a word
    EXPECT_EQ(group_of("vertebrae"), "bone");           // a prefix word
    EXPECT_EQ(group_of("Left-Cerebral-White-Matter"), "organs");
    EXPECT_EQ(group_of("skin"), "skip");
    EXPECT_EQ(group_of("Rectus femoris"), "muscle");  // not AAL's gyrus rectus
    EXPECT_EQ(group_of("Myocardium"), "organs");       // the heart, not a skeletal muscle
    EXPECT_EQ(group_of("mystery_blob"), "other");
    EXPECT_EQ(group_of(""), "other");
    LabelInfo L;
    L.name = "Segment_7";
    L.code = "SCT:999";
    L.code_meaning = "Spleen";
    EXPECT_EQ(group_label(L).group, "organs");  // unknown code, its meaning's name
    // Moves win; bad moves name what is wrong.
    std::vector<LabelInfo> names = {{1, "liver"}, {2, "femur_left"}};
    auto as = group_labels({1, 2, 3}, names, {{"femur_left", "organs"}, {"3", "bone"}});
    ASSERT_EQ(as.size(), 3u);
    EXPECT_EQ(as[0].group, "organs");
    EXPECT_EQ(as[1].group, "organs");
    EXPECT_NE(as[1].why.find("moved by the config"), std::string::npos);
    EXPECT_EQ(as[2].group, "bone");
    EXPECT_NE(error_of([&] { group_labels({1}, names, {{"spleen", "bone"}}); })
                  .find("no label is called \"spleen\""),
              std::string::npos);
    EXPECT_NE(error_of([&] { group_labels({1}, names, {{"liver", "bones"}}); })
                  .find("unknown group \"bones\""),
              std::string::npos);
    EXPECT_NE(error_of([&] { group_labels({1}, names, {{"femur_left", "bone"}}); })
                  .find("has no voxels"),
              std::string::npos);
}

namespace {

Grid mask(int dims, int lo, int hi, ScalarType t = ScalarType::UInt8) {
    Grid g;
    g.dims = {dims, dims, dims};
    g.type = t;
    g.set_geometry({-10, 5, 3}, {1.5, 1.5, 2}, {1, 0, 0, 0, 1, 0, 0, 0, 1});
    g.allocate();
    for (int k = lo; k < hi; ++k)
        for (int j = lo; j < hi; ++j)
            for (int i = lo; i < hi; ++i) g.set_stored(g.index(i, j, k), 1);
    return g;
}

}  // namespace

TEST(TotalSegmentator, MaskFolderIsOneLabelMap) {
    std::string dir = mt::temp_dir("ts_folder");
    save_image(mask(12, 1, 4), dir + "/liver.nii.gz");
    save_image(mask(12, 3, 6), dir + "/femur_left.nii.gz");  // overlaps liver at 3
    save_image(mask(12, 8, 10), dir + "/my_tumor.nii.gz");   // not a "total" class
    save_image(mask(12, 0, 0), dir + "/spleen.nii.gz");      // empty
    ASSERT_TRUE(is_mask_folder(dir));
    LoadedImage li = load_image(dir);
    const Grid& g = li.grid;
    EXPECT_EQ(g.dims[0], 12);
    EXPECT_NEAR(g.spacing().z, 2.0, 1e-9);
    EXPECT_EQ(g.stored(g.index(1, 1, 1)), 5);    // liver
    EXPECT_EQ(g.stored(g.index(4, 4, 4)), 75);   // femur_left
    EXPECT_EQ(g.stored(g.index(3, 3, 3)), 75);   // both: the larger value
    EXPECT_EQ(g.stored(g.index(9, 9, 9)), 118);  // the first value after the 117 classes
    EXPECT_EQ(g.stored(g.index(0, 0, 0)), 0);
    ASSERT_EQ(li.segments.size(), 4u);
    EXPECT_EQ(li.segments[0].name, "spleen");
    EXPECT_EQ(li.segments[3].name, "my_tumor");
    std::string notes;
    for (const auto& n : li.notes) notes += n + "\n";
    EXPECT_NE(notes.find("folder of 4 NIfTI masks"), std::string::npos) << notes;
    EXPECT_NE(notes.find("1 mask(s) empty"), std::string::npos) << notes;
    EXPECT_NE(notes.find("1 voxel(s) in more than one mask"), std::string::npos) << notes;
    // A mask on another grid is refused, naming it.
    save_image(mask(10, 1, 4), dir + "/zz_kidney_left.nii.gz");
    EXPECT_NE(error_of([&] { load_image(dir); }).find("zz_kidney_left.nii.gz: mask grid (10x10x10) differs"),
              std::string::npos)
        << error_of([&] { load_image(dir); });
    // Anything but NIfTI in the folder: not a mask folder (an image stack, say).
    std::string other = mt::temp_dir("ts_not");
    save_image(mask(12, 1, 4), other + "/liver.nii.gz");
    mt::write_text(other + "/readme.txt", "x");
    EXPECT_FALSE(is_mask_folder(other));
}

TEST(TotalSegmentator, BuiltinClassList) {
    auto L = load_label_descriptions("totalsegmentator");
    ASSERT_EQ(L.size(), 117u);
    EXPECT_EQ(L[4].value, 5);
    EXPECT_EQ(L[4].name, "liver");
}

TEST(Terminology, SegNrrdCodesRoundTrip) {
    std::string path = mt::temp_dir("seg_codes") + "/s.seg.nrrd";
    Grid g = mask(8, 1, 4);
    g.set_stored(g.index(6, 6, 6), 2);
    SaveOptions so;
    LabelInfo a{1, "Segment_1", {1, 0, 0}, 1, true, "SCT:272673000", "Bone"};
    LabelInfo b{2, "thing", {0, 1, 0}, 1, true};
    so.segments = {a, b};
    save_image(g, path, so);
    LoadedImage li = load_image(path);
    ASSERT_EQ(li.segments.size(), 2u);
    EXPECT_EQ(li.segments[0].code, "SCT:272673000");
    EXPECT_EQ(li.segments[0].code_meaning, "Bone");
    EXPECT_EQ(li.segments[1].code, "");
    EXPECT_EQ(group_label(li.segments[0]).group, "bone");
    EXPECT_EQ(group_label(li.segments[1]).group, "other");
}

TEST(LabelFormats, SlicerCsvWithTerminology) {
    std::string dir = mt::temp_dir("slicer_csv");
    const std::string header =
        "LabelValue,Name,Color_R,Color_G,Color_B,Color_A,Category_CodingScheme,Category_CodeValue,"
        "Category_CodeMeaning,Type_CodingScheme,Type_CodeValue,Type_CodeMeaning,TypeModifier_CodingScheme,"
        "TypeModifier_CodeValue,TypeModifier_CodeMeaning\n";
    mt::write_text(dir + "/t.csv", header +
                                       "1,seg_a,185,102,83,255,SCT,123037004,Anatomical Structure,SCT,64033007,Kidney,SCT,7771000,Left\n"
                                       "2,\"thigh, front\",192,104,88,128,SCT,85756007,Tissue,SCT,71616004,Muscle,,,\n"
                                       "3,plain,,,,,,,,,,,,,\n");
    EXPECT_EQ(label_description_format(dir + "/t.csv"), "3D Slicer CSV colour table");
    auto L = load_label_descriptions(dir + "/t.csv");
    ASSERT_EQ(L.size(), 3u);
    EXPECT_EQ(L[0].code, "SCT:64033007");
    EXPECT_EQ(L[0].code_meaning, "Kidney");
    EXPECT_DOUBLE_EQ(L[0].color[0], 185 / 255.0);
    EXPECT_EQ(L[1].name, "thigh, front");
    EXPECT_DOUBLE_EQ(L[1].opacity, 128 / 255.0);
    EXPECT_EQ(L[2].code, "");
    EXPECT_EQ(group_label(L[0]).group, "organs");  // by its code, SCT:64033007 Kidney
    EXPECT_EQ(group_label(L[1]).group, "muscle");  // by its code
    EXPECT_EQ(group_label(L[2]).group, "other");
    mt::write_text(dir + "/bad.csv", header + "1,a,1,2,3,4\n");
    EXPECT_NE(error_of([&] { load_label_descriptions(dir + "/bad.csv"); })
                  .find("bad.csv:2: expected 15 comma-separated fields (as the header), found 6"),
              std::string::npos)
        << error_of([&] { load_label_descriptions(dir + "/bad.csv"); });
    mt::write_text(dir + "/nohead.csv", "LabelValue,Colour\n1,2\n");
    EXPECT_NE(error_of([&] { load_label_descriptions(dir + "/nohead.csv"); })
                  .find("nohead.csv:1: a CSV colour table needs the columns LabelValue and Name"),
              std::string::npos);
}

TEST(LabelFormats, BinaryLut) {
    // MRIcron / ImageJ .lut: 256 reds, 256 greens, 256 blues; colours without names.
    std::string path = mt::temp_dir("lut") + "/aal.lut";
    std::string bytes(768, '\0');
    for (int v = 0; v < 256; ++v) {
        bytes[static_cast<size_t>(v)] = static_cast<char>(v);
        bytes[static_cast<size_t>(256 + v)] = static_cast<char>(255 - v);
        bytes[static_cast<size_t>(512 + v)] = static_cast<char>(v / 2);
    }
    mt::write_text(path, bytes);
    EXPECT_EQ(label_description_format(path), "MRIcron/ImageJ binary LUT (colours, no names)");
    auto L = load_label_descriptions(path);
    ASSERT_EQ(L.size(), 256u);
    EXPECT_EQ(L[200].value, 200);
    EXPECT_DOUBLE_EQ(L[200].color[0], 200 / 255.0);
    EXPECT_DOUBLE_EQ(L[200].color[1], 55 / 255.0);
    EXPECT_DOUBLE_EQ(L[200].color[2], 100 / 255.0);
    EXPECT_EQ(L[200].name, "");
    // 768 bytes of text are still read as text (and fail as such here).
    std::string text(767, 'a');
    mt::write_text(path, text + "\n");
    EXPECT_NE(error_of([&] { load_label_descriptions(path); }).find("not a label description line"),
              std::string::npos);
}
