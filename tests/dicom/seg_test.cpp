// DICOM SEG: the phantom's labels written by DCMTK's dcmseg (binary and fractional) and read
// back on their own geometry and on the CT's grid; segment names and colours; overlaps; the
// CLI description; and a scene with a DICOM CT folder and a SEG (or NIfTI) label map that
// builds and renders.
#include <algorithm>
#include <cmath>
#include <map>

#include "tests/dicom/dicom_fixtures.h"
#include "loaders/labels/labels.h"
#include "ui/scene/scene.h"

using namespace mvr;
using namespace mvr::dicom_test;
namespace mt = mvr::testing;

namespace {

std::vector<LabelInfo> real_labels(const Phantom& ph) {
    std::vector<LabelInfo> out;
    for (const auto& l : ph.labels_info)
        if (l.value != 0) out.push_back(l);
    return out;
}

struct Written {
    Phantom ph;
    std::string dir, ct_dir, seg;
    std::map<int, int> value_of_segment;  // SEG segment number -> phantom label value
    std::string ct_series;
};

Written write_case(const std::string& tag, bool fractional) {
    Written w;
    w.ph = oblique_phantom(40);
    w.dir = mt::temp_dir(tag);
    w.ct_dir = w.dir + "/ct";
    dicom::SeriesWriteOptions so;
    so.series_uid = "1.2.826.0.1.3680043.2.1125.9.1";
    so.frame_of_reference_uid = "1.2.826.0.1.3680043.2.1125.9.2";
    so.shuffle_seed = 11;
    w.ct_series = so.series_uid;
    dicom::write_series(w.ph.ct, w.ct_dir, so);
    dicom::SegWriteOptions sg;
    sg.fractional = fractional;
    sg.referenced_series_uid = so.series_uid;
    sg.frame_of_reference_uid = so.frame_of_reference_uid;
    w.seg = w.dir + "/labels.seg.dcm";
    std::vector<LabelInfo> labels = real_labels(w.ph);
    dicom::write_seg(w.ph.labels, labels, w.seg, sg);
    for (size_t i = 0; i < labels.size(); ++i)
        w.value_of_segment[static_cast<int>(i + 1)] = labels[i].value;
    return w;
}

// Every labelled voxel of `g` maps through world space onto a phantom voxel of that label,
// and the counts agree.
void expect_labels_match(const Grid& g, const Written& w) {
    Mat4 to_ph = inverse(w.ph.labels.index_to_world) * g.index_to_world;
    std::map<int, size_t> count_seg, count_ph;
    for (int k = 0; k < g.dims[2]; ++k)
        for (int j = 0; j < g.dims[1]; ++j)
            for (int i = 0; i < g.dims[0]; ++i) {
                int s = static_cast<int>(g.stored(g.index(i, j, k)));
                if (!s) continue;
                Vec3 q = to_ph.point({double(i), double(j), double(k)});
                Vec3 r{std::round(q.x), std::round(q.y), std::round(q.z)};
                ASSERT_LT(length(q - r), 1e-3);
                int want = static_cast<int>(
                    w.ph.labels.stored(w.ph.labels.index(int(r.x), int(r.y), int(r.z))));
                ASSERT_EQ(w.value_of_segment.at(s), want) << i << "," << j << "," << k;
                ++count_seg[w.value_of_segment.at(s)];
            }
    for (size_t v = 0; v < w.ph.labels.voxel_count(); ++v)
        if (int x = static_cast<int>(w.ph.labels.stored(v))) ++count_ph[x];
    EXPECT_EQ(count_seg, count_ph);
}

}  // namespace

TEST(DicomSeg, BinarySegOnItsOwnGeometry) {
    Written w = write_case("dicom_seg_binary", false);
    EXPECT_EQ(format_from_path(w.seg), ImageFormat::Dicom);
    LoadedImage li = load_image(w.seg);
    EXPECT_TRUE(has_note(li, "DICOM SEG (BINARY)")) << notes_of(li);
    EXPECT_TRUE(has_note(li, "drawn on series " + w.ct_series)) << notes_of(li);
    expect_labels_match(li.grid, w);
    // Segment names and recommended colours become the tissue table.
    std::vector<LabelInfo> labels = real_labels(w.ph);
    ASSERT_EQ(li.segments.size(), labels.size());
    for (size_t i = 0; i < labels.size(); ++i) {
        EXPECT_EQ(li.segments[i].value, static_cast<int>(i + 1));
        EXPECT_EQ(li.segments[i].name, labels[i].name);
        for (int c = 0; c < 3; ++c)
            EXPECT_NEAR(li.segments[i].color[c], labels[i].color[c], 1.0 / 255) << labels[i].name;
    }
}

TEST(DicomSeg, FractionalSegGivesTheSameLabels) {
    Written w = write_case("dicom_seg_fractional", true);
    LoadedImage li = load_image(w.seg);
    EXPECT_TRUE(has_note(li, "DICOM SEG (FRACTIONAL)")) << notes_of(li);
    EXPECT_TRUE(has_note(li, "fraction is >= 0.5")) << notes_of(li);
    expect_labels_match(li.grid, w);
}

TEST(DicomSeg, OnTheReferencedCtGrid) {
    Written w = write_case("dicom_seg_on_ct", false);
    LoadedImage ct = load_image(w.ct_dir);
    LoadedImage li = dicom::load_seg(w.seg, &ct.grid);
    EXPECT_TRUE(has_note(li, "placed on the reference grid")) << notes_of(li);
    ASSERT_TRUE(same_geometry(li.grid, ct.grid));
    // The CT was loaded with its slice axis along the normal: slice k is phantom slice N-1-k.
    const int N = ct.grid.dims[2];
    for (int k = 0; k < N; ++k)
        for (int j = 0; j < ct.grid.dims[1]; ++j)
            for (int i = 0; i < ct.grid.dims[0]; ++i) {
                int s = static_cast<int>(li.grid.stored(li.grid.index(i, j, k)));
                int want = static_cast<int>(w.ph.labels.stored(w.ph.labels.index(i, j, N - 1 - k)));
                ASSERT_EQ(s ? w.value_of_segment.at(s) : 0, want) << i << "," << j << "," << k;
            }
}

TEST(DicomSeg, OverlappingSegmentsLaterWins) {
    Phantom ph = oblique_phantom(32);
    std::string dir = mt::temp_dir("dicom_seg_overlap");
    // Segment 1 "hips" covers both hip bones; segment 2 "right hip" the right one again.
    std::vector<LabelInfo> segs = {{31, "hips", {1, 0, 0}, 1, true},
                                   {32, "right hip", {0, 0, 1}, 1, true}};
    dicom::SegWriteOptions o;
    o.covers[31] = {31, 32};
    o.covers[32] = {32};
    dicom::write_seg(ph.labels, segs, dir + "/o.dcm", o);
    LoadedImage li = load_image(dir + "/o.dcm");
    size_t left = 0, right = 0;
    for (size_t v = 0; v < ph.labels.voxel_count(); ++v) {
        left += ph.labels.stored(v) == 31;
        right += ph.labels.stored(v) == 32;
    }
    ASSERT_GT(right, 0u);
    EXPECT_TRUE(has_note(li, std::to_string(right) + " voxel(s) claimed by more than one segment: "
                                                     "the segment of the later frame wins"))
        << notes_of(li);
    size_t one = 0, two = 0;
    for (size_t v = 0; v < li.grid.voxel_count(); ++v) {
        one += li.grid.stored(v) == 1;
        two += li.grid.stored(v) == 2;
    }
    EXPECT_EQ(one, left);
    EXPECT_EQ(two, right);
}

TEST(DicomSeg, DescribeListsTheSegments) {
    Written w = write_case("dicom_seg_describe", false);
    std::string info = dicom::describe(w.seg);
    EXPECT_CONTAINS(info, "DICOM SEG: " + w.seg);
    EXPECT_CONTAINS(info, "type BINARY");
    EXPECT_CONTAINS(info, "drawn on series " + w.ct_series);
    std::vector<LabelInfo> labels = real_labels(w.ph);
    EXPECT_CONTAINS(info, "segments (" + std::to_string(labels.size()) + ")");
    EXPECT_CONTAINS(info, "femur_left");
    // The folder view lists both the CT series and the SEG.
    std::string folder = dicom::describe(w.dir);
    EXPECT_CONTAINS(folder, w.ct_series);
    EXPECT_CONTAINS(folder, "SEG #");
    // The folder loads the CT (the SEG is not the default).
    EXPECT_EQ(load_image(w.dir).grid.dims, w.ph.ct.dims);
}

TEST(DicomSeg, CielabRoundTrip) {
    for (auto rgb : {std::array<double, 3>{1, 0, 0},
                     {0, 1, 0},
                     {0, 0, 1},
                     {0.5, 0.5, 0.5},
                     {0.87, 0.51, 0.4},
                     {0, 0, 0},
                     {1, 1, 1}}) {
        auto back = dicom::cielab_to_rgb(dicom::rgb_to_cielab(rgb));
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(back[c], rgb[c], 1.0 / 255);
    }
    // D65 white is L = 100, a = b = 0: 65535, 32896, 32896.
    auto white = dicom::rgb_to_cielab({1, 1, 1});
    EXPECT_EQ(white[0], 65535);
    EXPECT_NEAR(white[1], 32896, 2);
    EXPECT_NEAR(white[2], 32896, 2);
}

TEST(DicomSeg, SceneWithDicomCtAndSegRenders) {
    Written w = write_case("dicom_scene", false);
    save_image(w.ph.labels, w.dir + "/labels.nii.gz");
    for (const char* labels : {"labels.seg.dcm", "labels.nii.gz"}) {
        SCOPED_TRACE(labels);
        // Bone by segment names (SEG) or label values (NIfTI): both name the same voxels.
        bool seg = std::string(labels).find(".dcm") != std::string::npos;
        std::string bone = seg ? R"(["hip_bone_left", "hip_bone_right", "sacrum", "femur_left",
                                    "femur_right", "coccyx", "vertebra_l5"])"
                               : "[31, 32, 33, 34, 35, 36, 37]";
        mt::write_text(
            w.dir + "/scene.json",
            std::string(R"({
  "data": {"ct": "ct", "labels": ")") +
                labels + R"("},
  "tissues": [
    {"name": "bone", "labels": )" +
                bone + R"(, "transfer_function": "preset:mvr-bone"},
    {"name": "muscle", "labels": )" +
                (seg ? std::string(R"(["quadriceps_left", "quadriceps_right"])") : "[17, 18]") +
                R"(,
     "transfer_function": "preset:mvr-muscle"}
  ],
  "camera": {"view": "anterior"},
  "render": {"size": [96, 96]}
})");
        Scene s = build_scene(parse_scene(w.dir + "/scene.json"));
        std::string plan = s.plan.str();
        ASSERT_EQ(s.plan.volumes.size(), 2u) << plan;
        size_t bone_voxels = 0;
        for (size_t v = 0; v < w.ph.labels.voxel_count(); ++v) {
            double x = w.ph.labels.stored(v);
            bone_voxels += x >= 31 && x <= 37;
        }
        bool found = false;
        for (const auto& e : s.plan.entries)
            if (e.name == "bone") {
                found = true;
                EXPECT_EQ(e.label_voxels, bone_voxels) << plan;
            }
        EXPECT_TRUE(found) << plan;
        if (seg) {
            EXPECT_CONTAINS(plan, "DICOM SEG (BINARY)");
        }
        EXPECT_CONTAINS(plan, "DICOM series");
        Image im = render_scene(s);
        ASSERT_EQ(im.width, 96);
        size_t lit = 0;
        for (size_t p = 0; p < im.pixel_count(); ++p) lit += im.rgba[4 * p + 3] > 0.05f;
        EXPECT_GT(lit, 200u) << plan;
        EXPECT_EQ(count_non_finite(im), 0u);
    }
}

TEST(DicomSeg, TerminologyCodesRoundTripAndGroup) {
    // What mvr writes it reads back: the segmented property type code, and with it the group.
    Phantom ph = oblique_phantom(32);
    std::string dir = mt::temp_dir("dicom_seg_codes");
    LabelInfo hip{31, "Segment 1", {1, 0, 0}, 1, true, "SCT:272673000", "Bone"};
    LabelInfo bladder{41, "urinary_bladder", {1, 1, 0}, 1, true};
    dicom::write_seg(ph.labels, {hip, bladder}, dir + "/c.dcm", {});
    LoadedImage li = load_image(dir + "/c.dcm");
    ASSERT_EQ(li.segments.size(), 2u);
    EXPECT_EQ(li.segments[0].name, "Segment 1");
    EXPECT_EQ(li.segments[0].code, "SCT:272673000");
    EXPECT_EQ(li.segments[0].code_meaning, "Bone");
    EXPECT_EQ(group_label(li.segments[0]).group, "bone");
    EXPECT_EQ(li.segments[1].code, "SCT:85756007");  // "Tissue", the name as its meaning
    EXPECT_EQ(li.segments[1].code_meaning, "urinary_bladder");
    EXPECT_EQ(group_label(li.segments[1]).group, "organs");
}

TEST(DicomSeg, RealSegTerminologyGroupsTheLiver) {
    // pydicom's liver_1frame.dcm (a real SEG): its property type is SRT T-62000 "Liver", a
    // code the table does not list; the meaning groups it.
    if (!have_pydicom("liver_1frame.dcm")) return;
    LoadedImage li = load_image(pydicom("liver_1frame.dcm"));
    ASSERT_EQ(li.segments.size(), 1u);
    EXPECT_EQ(li.segments[0].code, "SRT:T-62000");
    EXPECT_EQ(li.segments[0].code_meaning, "Liver");
    LabelAssignment a = group_label(li.segments[0]);
    EXPECT_EQ(a.group, "organs");
}
