// Automatic tissues from real label-map layouts: a TotalSegmentator folder and multi-label
// file, ITK-SNAP, Slicer, AAL and FreeSurfer descriptions. Each loads, groups as
// data/label_groups.tsv says, and renders: the pixel over each block has the colour of its
// group's preset at the block's CT value.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>

#include "loaders/image_io.h"
#include "loaders/labels/labels.h"
#include "plugin/base/error.h"
#include "tests/test_util.h"
#include "ui/scene/scene.h"

using namespace mvr;
namespace mt = mvr::testing;

namespace {

// Five 8-voxel blocks in a row along x (2 mm voxels), air around them.
struct Block {
    const char* ts_class;  // TotalSegmentator class
    int value;             // its "total" value
    int hu;
    const char* group;
};
const Block kBlocks[] = {{"gluteus_maximus_left", 80, 50, "muscle"},
                         {"femur_left", 75, 1000, "bone"},
                         {"liver", 5, 60, "organs"},
                         {"aorta", 52, 300, "vessels"},
                         {"lung_upper_lobe_left", 10, -700, "lungs"}};
constexpr int kN = 5;

Grid empty_grid(ScalarType t, double fill) {
    Grid g;
    g.dims = {60, 24, 24};
    g.type = t;
    g.set_geometry({-40, 10, 5}, {2, 2, 2}, {1, 0, 0, 0, 1, 0, 0, 0, 1});
    g.allocate();
    for (size_t v = 0; v < g.voxel_count(); ++v) g.set_stored(v, fill);
    return g;
}

template <typename F>
void each_voxel(int b, F&& f) {
    for (int k = 8; k < 16; ++k)
        for (int j = 8; j < 16; ++j)
            for (int i = 2 + 12 * b; i < 10 + 12 * b; ++i) f(i, j, k);
}

Grid synthetic_ct() {
    Grid g = empty_grid(ScalarType::Int16, -1000);
    for (int b = 0; b < kN; ++b)
        each_voxel(b, [&](int i, int j, int k) { g.set_stored(g.index(i, j, k), kBlocks[b].hu); });
    return g;
}

// values[b]: the label of block b.
Grid synthetic_labels(const std::vector<int>& values) {
    Grid g = empty_grid(ScalarType::UInt8, 0);
    for (int b = 0; b < kN; ++b)
        each_voxel(b, [&](int i, int j, int k) { g.set_stored(g.index(i, j, k), values[b]); });
    return g;
}

Vec3 block_centre(const Grid& g, int b) {
    return g.index_to_world.point({5.5 + 12 * b, 11.5, 11.5});
}

// The unpremultiplied colour and the opacity of the pixel over a world point.
std::array<double, 4> pixel_at(const Image& im, const Camera& cam, Vec3 p) {
    ViewBasis vb = view_basis(cam, im.width, im.height);
    Vec3 d = p - cam.position;
    double z = dot(d, vb.forward);
    double nx = dot(d, vb.right) / (z * vb.half_w), ny = dot(d, vb.up) / (z * vb.half_h);
    int x = static_cast<int>((nx + 1) * 0.5 * im.width), y = static_cast<int>((1 - ny) * 0.5 * im.height);
    const float* px = &im.rgba[(static_cast<size_t>(y) * im.width + x) * 4];
    double a = px[3];
    if (a <= 0) return {0, 0, 0, 0};
    return {px[0] / a, px[1] / a, px[2] / a, a};
}

std::string scene_file(const std::string& dir, const std::string& data, const std::string& tissues = "") {
    std::string path = dir + "/scene.json";
    mt::write_text(path, "{\"data\": " + data + (tissues.empty() ? "" : ", \"tissues\": " + tissues) +
                             ", \"render\": {\"size\": [160, 80]}}");
    return path;
}

// Builds and renders; checks each block's group (by the plan) and its pixel colour (by the
// group's preset at the block's CT value). `expect[b]` is the group block b must land in.
void check_render(const std::string& config, const std::vector<std::string>& expect) {
    SCOPED_TRACE(config + ": " + mt::read_text(config));
    Scene s = build_scene(parse_scene(config));
    std::map<std::string, const PlanEntry*> entry;
    for (const auto& e : s.plan.entries) entry[e.name] = &e;
    Image im = render_scene(s);
    Grid ct = synthetic_ct();
    for (int b = 0; b < kN; ++b) {
        SCOPED_TRACE(std::string("block ") + std::to_string(b) + " (" + kBlocks[b].ts_class + ")");
        ASSERT_TRUE(entry.count(expect[b])) << s.plan.str();
        EXPECT_TRUE(entry[expect[b]]->kept) << s.plan.str();
        const auto& groups = label_groups();
        std::string preset;
        for (const auto& g : groups)
            if (g.name == expect[b]) preset = g.preset;
        ASSERT_EQ(entry[expect[b]]->tf_source, "preset:" + preset);
        TransferFunction tf;
        for (const auto& v : s.plan.volumes)
            if (v.name == expect[b]) tf = v.tf;
        Rgb want = tf.color_at(kBlocks[b].hu);
        auto got = pixel_at(im, s.camera, block_centre(ct, b));
        if (tf.opacity_at(kBlocks[b].hu) <= 0) {  // lung air under a soft-tissue preset
            EXPECT_LT(got[3], 0.01);
            continue;
        }
        EXPECT_GT(got[3], 0.02);
        EXPECT_NEAR(got[0], want.r, 0.06);
        EXPECT_NEAR(got[1], want.g, 0.06);
        EXPECT_NEAR(got[2], want.b, 0.06);
    }
    // Air between the blocks stays empty.
    Vec3 between = (block_centre(ct, 0) + block_centre(ct, 1)) * 0.5;
    EXPECT_LT(pixel_at(im, s.camera, between)[3], 0.01);
}

std::vector<std::string> table_groups() {
    std::vector<std::string> g;
    for (const auto& b : kBlocks) g.push_back(b.group);
    return g;
}

}  // namespace

TEST(AutoTissues, TotalSegmentatorFolder) {
    std::string dir = mt::temp_dir("auto_ts_folder");
    save_image(synthetic_ct(), dir + "/ct.nii.gz");
    std::string masks = dir + "/segmentations";
    std::filesystem::create_directories(masks);
    for (int b = 0; b < kN; ++b) {
        std::vector<int> v(kN, 0);
        v[b] = 1;
        save_image(synthetic_labels(v), masks + "/" + kBlocks[b].ts_class + ".nii.gz");
    }
    save_image(synthetic_labels({0, 0, 0, 0, 0}), masks + "/spleen.nii.gz");  // present, empty
    std::string cfg = scene_file(dir, "{\"ct\": \"ct.nii.gz\", \"labels\": \"segmentations\"}");
    check_render(cfg, table_groups());
    Scene s = build_scene(parse_scene(cfg));
    std::string plan = s.plan.str();
    EXPECT_NE(plan.find("75 femur_left -> bone: name \"femur_left\""), std::string::npos) << plan;
    EXPECT_NE(plan.find("52 aorta -> vessels"), std::string::npos) << plan;
    EXPECT_NE(plan.find("folder of 6 NIfTI masks"), std::string::npos) << plan;
}

TEST(AutoTissues, TotalSegmentatorMultiLabelAndMove) {
    std::string dir = mt::temp_dir("auto_ts_multi");
    save_image(synthetic_ct(), dir + "/ct.nii.gz");
    std::vector<int> values;
    for (const auto& b : kBlocks) values.push_back(b.value);
    save_image(synthetic_labels(values), dir + "/segmentations.nii.gz");
    // No names given: the file name says TotalSegmentator, so its class order is used.
    std::string cfg = scene_file(dir, "{\"ct\": \"ct.nii.gz\", \"labels\": \"segmentations.nii.gz\"}");
    check_render(cfg, table_groups());
    // The same under another name, with the built-in class list named.
    std::filesystem::rename(dir + "/segmentations.nii.gz", dir + "/multi.nii.gz");
    cfg = scene_file(dir, "{\"ct\": \"ct.nii.gz\", \"labels\": \"multi.nii.gz\", \"label_names\": \"totalsegmentator\"}",
                     "\"auto\"");
    check_render(cfg, table_groups());
    // Moves: the liver to "other" by name, the aorta (52) to "organs" by value.
    cfg = scene_file(dir, "{\"ct\": \"ct.nii.gz\", \"labels\": \"multi.nii.gz\", \"label_names\": \"totalsegmentator\"}",
                     "{\"auto\": true, \"move\": {\"liver\": \"other\", \"52\": \"organs\"}}");
    check_render(cfg, {"muscle", "bone", "other", "organs", "lungs"});
    std::string plan = build_scene(parse_scene(cfg)).plan.str();
    EXPECT_NE(plan.find("5 liver -> other: moved by the config (the table says organs"), std::string::npos) << plan;
    // A bad move: the config's file and line.
    cfg = scene_file(dir, "{\"ct\": \"ct.nii.gz\", \"labels\": \"multi.nii.gz\", \"label_names\": \"totalsegmentator\"}",
                     "{\"auto\": true, \"move\": {\"livre\": \"other\"}}");
    try {
        build_scene(parse_scene(cfg));
        ADD_FAILURE() << "no error";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("scene.json:1: \"move\": no label is called \"livre\""),
                  std::string::npos)
            << e.what();
    }
    cfg = scene_file(dir, "{\"ct\": \"ct.nii.gz\", \"labels\": \"multi.nii.gz\"}",
                     "{\"auto\": true, \"move\": {\"liver\": \"bones\"}}");
    try {
        parse_scene(cfg);
        ADD_FAILURE() << "no error";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("unknown group \"bones\""), std::string::npos) << e.what();
    }
}

TEST(AutoTissues, DescriptionFormats) {
    std::string dir = mt::temp_dir("auto_formats");
    save_image(synthetic_ct(), dir + "/ct.nii.gz");
    save_image(synthetic_labels({1, 2, 3, 4, 5}), dir + "/labels.nii.gz");
    const std::string data = "{\"ct\": \"ct.nii.gz\", \"labels\": \"labels.nii.gz\", \"label_names\": ";
    // ITK-SNAP
    mt::write_text(dir + "/itksnap.txt",
                   "# ITK-SnAP Label Description File\n"
                   "    0     0    0    0        0  0  0    \"Clear Label\"\n"
                   "    1   192  104   88        1  1  1    \"Gluteus maximus\"\n"
                   "    2   241  214  145        1  1  1    \"Left femur\"\n"
                   "    3   221  130  101        1  1  1    \"Liver\"\n"
                   "    4   216  101   79        1  1  1    \"Abdominal aorta\"\n"
                   "    5   197  165  145        1  1  1    \"Left lung\"\n");
    check_render(scene_file(dir, data + "\"itksnap.txt\"}"), table_groups());
    // 3D Slicer colour table (GenericAnatomyColors style names)
    mt::write_text(dir + "/colors.ctbl",
                   "# Color table file colors.ctbl\n# 6 values\n0 Background 0 0 0 0\n"
                   "1 muscle 192 104 88 255\n2 bone 241 214 145 255\n3 liver 221 130 101 255\n"
                   "4 artery 216 101 79 255\n5 lung 197 165 145 255\n");
    check_render(scene_file(dir, data + "\"colors.ctbl\"}"), table_groups());
    // FreeSurfer LUT: a brain atlas has no muscle; its names group into what they are.
    mt::write_text(dir + "/FreeSurferColorLUT.txt",
                   "#No. Label Name:                R   G   B   A\n"
                   "1   Muscle                      200 70  50  0\n"
                   "2   Skull                       255 165 0   0\n"
                   "3   Left-Cerebral-White-Matter  245 245 245 0\n"
                   "4   Left-vessel                 160 32  240 0\n"
                   "5   Right-Lung                  120 120 220 0\n");
    check_render(scene_file(dir, data + "\"FreeSurferColorLUT.txt\"}"), table_groups());
    // AAL: every region is brain, so organs (the CT values still pick each preset's colour).
    mt::write_text(dir + "/aal.nii.txt",
                   "1 Precentral_L 2001\n2 Precentral_R 2002\n3 Frontal_Sup_L 2101\n"
                   "4 Rectus_L 2701\n5 Cerebelum_Crus1_L 9001\n");
    check_render(scene_file(dir, data + "\"aal.nii.txt\"}"),
                 {"organs", "organs", "organs", "organs", "organs"});
    // No names at all: every label is "other", and the plan says how to name them.
    Scene s = build_scene(parse_scene(scene_file(dir, "{\"ct\": \"ct.nii.gz\", \"labels\": \"labels.nii.gz\"}")));
    ASSERT_EQ(s.plan.entries.size(), 1u);
    EXPECT_EQ(s.plan.entries[0].name, "other");
    EXPECT_NE(s.plan.str().find("5 label(s) have no name"), std::string::npos) << s.plan.str();
    // An unnamed label around everything (k-means labels the background too) is not drawn.
    Grid around = synthetic_labels({1, 2, 3, 4, 5});
    for (size_t v = 0; v < around.voxel_count(); ++v)
        if (around.stored(v) == 0) around.set_stored(v, 9);
    save_image(around, dir + "/around.nii.gz");
    s = build_scene(parse_scene(scene_file(dir, "{\"ct\": \"ct.nii.gz\", \"labels\": \"around.nii.gz\"}")));
    EXPECT_EQ(s.plan.entries[0].labels, (std::vector<int>{1, 2, 3, 4, 5}));
    EXPECT_NE(s.plan.str().find("9 -> skip: no name, and it fills all eight corners of the grid"),
              std::string::npos)
        << s.plan.str();
}

TEST(AutoTissues, PhantomAutoMatchesItsTable) {
    std::string dir = mt::temp_dir("auto_phantom");
    Scene a = build_scene(parse_scene(scene_file(dir, "{\"ct\": \"phantom\", \"phantom\": {\"size\": 48}}", "\"auto\"")));
    std::map<std::string, std::vector<int>> got;
    for (const auto& e : a.plan.entries) got[e.name] = e.labels;
    for (const auto& g : phantom_label_groups()) EXPECT_EQ(got[g.name], g.labels) << g.name;
    EXPECT_EQ(got.size(), 3u);
    std::string plan = a.plan.str();
    EXPECT_NE(plan.find("1 skin -> skip"), std::string::npos) << plan;
}

TEST(SceneCamera, InvisibleTissuesFrameTheAutomaticCamera) {
    // Renders of subsets of one scene line up: "visible": false leaves the framing alone.
    std::string dir = mt::temp_dir("invisible_frame");
    auto config = [&](bool organs_visible, bool bone_visible) {
        std::string path = dir + "/s.json";
        mt::write_text(path, std::string("{\"data\": {\"ct\": \"phantom\", \"phantom\": {\"size\": 48}}, \"tissues\": [") +
                                 "{\"name\": \"muscle\", \"labels\": [11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23], "
                                 "\"transfer_function\": \"preset:mvr-muscle\", \"visible\": false}," +
                                 "{\"name\": \"bone\", \"labels\": [31, 32, 33, 34, 35, 36, 37], \"visible\": " +
                                 (bone_visible ? "true" : "false") + ", \"transfer_function\": \"preset:mvr-bone\"}," +
                                 "{\"name\": \"organs\", \"labels\": [41, 42, 43], \"visible\": " +
                                 (organs_visible ? "true" : "false") + ", \"transfer_function\": \"preset:mvr-organs\"}]}");
        return build_scene(parse_scene(path));
    };
    Scene all = config(true, true), bone = config(false, true), organs = config(true, false);
    EXPECT_EQ(bone.plan.volumes.size(), 1u);
    EXPECT_EQ(organs.plan.volumes.size(), 1u);
    for (const Scene* s : {&bone, &organs}) {
        EXPECT_LT(length(s->camera.position - all.camera.position), 1e-9);
        EXPECT_LT(length(s->camera.focal_point - all.camera.focal_point), 1e-9);
    }
}

TEST(AutoTissues, AtlasOfAnotherLabelMapUsesTheGroups) {
    // "atlas": one volume per label; a label map other than the phantom's put every label under
    // "organs" (soft-tissue preset), bones included.
    std::string dir = mt::temp_dir("atlas_groups");
    save_image(synthetic_ct(), dir + "/ct.nii.gz");
    std::vector<int> values;
    for (const auto& b : kBlocks) values.push_back(b.value);
    Grid labels = synthetic_labels(values);
    labels.set_stored(labels.index(0, 0, 0), 129);  // a voxel of "skin" (value 129 below)
    save_image(labels, dir + "/multi.nii.gz");
    mt::write_text(dir + "/names.txt", "80 gluteus_maximus_left\n75 femur_left\n5 liver\n52 aorta\n"
                                       "10 lung_upper_lobe_left\n129 skin\n");
    Scene s = build_scene(parse_scene(scene_file(
        dir, "{\"ct\": \"ct.nii.gz\", \"labels\": \"multi.nii.gz\", \"label_names\": \"names.txt\", \"atlas\": {}}")));
    std::map<std::string, std::string> tf;
    for (const auto& e : s.plan.entries) tf[e.name] = e.tf_source.substr(0, e.tf_source.find(' '));
    EXPECT_EQ(tf["gluteus_maximus_left"], "preset:ct-muscle");
    EXPECT_EQ(tf["femur_left"], "preset:ct-bone");
    EXPECT_EQ(tf["liver"], "preset:ct-soft-tissue");
    EXPECT_EQ(tf["aorta"], "preset:ct-soft-tissue");
    EXPECT_EQ(tf["lung_upper_lobe_left"], "preset:ct-lung");
    EXPECT_FALSE(tf.count("skin"));
    EXPECT_EQ(s.plan.entries.size(), 5u);
}
