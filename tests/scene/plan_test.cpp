// The render plan: what is kept, what is left out and why, crop boxes and memory.
#include <gtest/gtest.h>

#include <set>

#include "plugin/base/error.h"
#include "tests/test_util.h"
#include "ui/scene/scene.h"

using namespace mvr;
namespace tu = mvr::testing;

namespace {

Scene build(const std::string& text) {
    std::string dir = tu::temp_dir("plan");
    tu::write_text(dir + "/s.json", text);
    return build_scene(parse_scene(dir + "/s.json"));
}

}  // namespace

TEST(Plan, LeavesOutInvisibleEmptyAndTransparentTissues) {
    Scene s = build(R"({
  "data": {"ct": "phantom", "phantom": {"size": 48}},
  "tissues": [
    {"name": "bone", "labels": [31, 32, 33, 34, 35], "transfer_function": "preset:ct-bone"},
    {"name": "hidden", "labels": [41], "transfer_function": "preset:ct-bone", "visible": false},
    {"name": "nothing", "labels": [99, 100], "transfer_function": "preset:ct-bone"},
    {"name": "clear", "labels": [42], "transfer_function": {"opacity": [[0, 0], [1, 0]]}}
  ]
})");
    ASSERT_EQ(s.plan.volumes.size(), 1u);
    EXPECT_EQ(s.plan.volumes[0].name, "bone");
    std::string p = s.plan.str();
    EXPECT_NE(p.find("hidden: invisible"), std::string::npos) << p;
    EXPECT_NE(p.find("nothing: empty: labels 99-100 have no voxels"), std::string::npos) << p;
    EXPECT_NE(p.find("clear: transparent"), std::string::npos) << p;
    // Not loaded: the invisible tissue has no mask.
    for (const auto& e : s.plan.entries) {
        if (e.name == "hidden") {
            EXPECT_EQ(e.mask_bytes, 0u);
        }
        if (e.name == "bone") {
            EXPECT_GT(e.mask_bytes, 0u);
        }
    }
    // Labels in no tissue are reported.
    EXPECT_NE(p.find("labels in no tissue"), std::string::npos) << p;
}

TEST(Plan, CropBoxIsTheLabelBoundingBoxPlusOneVoxel) {
    Scene s = build(R"({"data": {"ct": "phantom", "phantom": {"size": 48}},
      "tissues": [{"name": "bladder", "labels": [41], "transfer_function": "preset:ct-soft-tissue"}]})");
    ASSERT_EQ(s.plan.volumes.size(), 1u);
    const RenderVolume& v = s.plan.volumes[0];
    PhantomOptions po;
    po.size = 48;
    Phantom ph = make_pelvis_phantom(po);
    IndexBox bb;
    bb.lo = {1 << 30, 1 << 30, 1 << 30};
    bb.hi = {-1, -1, -1};
    for (int k = 0; k < ph.labels.dims[2]; ++k)
        for (int j = 0; j < ph.labels.dims[1]; ++j)
            for (int i = 0; i < ph.labels.dims[0]; ++i)
                if (ph.labels.as<uint8_t>()[ph.labels.index(i, j, k)] == 41) {
                    int c[3] = {i, j, k};
                    for (int a = 0; a < 3; ++a) bb.lo[a] = std::min(bb.lo[a], c[a]), bb.hi[a] = std::max(bb.hi[a], c[a]);
                }
    for (int a = 0; a < 3; ++a) {
        EXPECT_EQ(v.crop.lo[a], std::max(0, bb.lo[a] - 1));
        EXPECT_EQ(v.crop.hi[a], std::min(ph.labels.dims[a] - 1, bb.hi[a] + 1));
    }
    // The mask covers exactly the label's voxels.
    size_t on = 0;
    for (uint8_t m : *v.mask) on += m == 255;
    size_t count = 0;
    for (size_t i = 0; i < ph.labels.voxel_count(); ++i) count += ph.labels.as<uint8_t>()[i] == 41;
    EXPECT_EQ(on, count);
    // CT voxels are shared, not copied.
    EXPECT_EQ(v.grid->data->size(), ph.ct.bytes());
}

TEST(Plan, MemoryIsReported) {
    Scene s = build_scene(default_scene());
    std::string p = s.plan.str();
    EXPECT_NE(p.find("memory: CT"), std::string::npos);
    EXPECT_NE(p.find("resident / (CT + labels)"), std::string::npos);
    size_t resident = s.plan.ct_bytes + s.plan.mask_bytes + s.plan.table_bytes;
    EXPECT_LE(resident, 2 * (s.plan.ct_bytes + s.plan.label_bytes));
}

TEST(Plan, ManyVolumesStayWithinTwiceTheInput) {
    // The atlas (one volume per label, each with its own table): the tables of masked volumes
    // hold no premultiplied copy (their packets do not read one), which keeps it under 2x.
    Scene s = build_scene(parse_scene(tu::source_path("sample_configs/atlas.json")));
    ASSERT_GE(s.plan.volumes.size(), 90u);
    size_t resident = s.plan.ct_bytes + s.plan.mask_bytes + s.plan.table_bytes;
    // Tables and bricks counted, each distinct table once (parcels of a label, and labels of
    // one group's preset, share theirs): the kernel's 6 floats an entry at least.
    std::set<std::string> distinct;
    for (const auto& v : s.plan.volumes) distinct.insert(v.tf.cache_key());
    EXPECT_GT(s.plan.table_bytes, distinct.size() * 4097 * 6 * sizeof(float));
    EXPECT_LT(s.plan.table_bytes, s.plan.volumes.size() * volume_memory(s.plan.volumes[0], s.plan.settings).total())
        << "shared tables are counted once";
    EXPECT_LE(resident, 2 * (s.plan.ct_bytes + s.plan.label_bytes));
    RenderStats st;
    RenderSettings rs = s.plan.settings;
    rs.width = rs.height = 64;
    Image im = render_cpu(s.plan.volumes, s.camera, rs, &st);
    EXPECT_GT(st.packet_rays, 0u);  // masked packets, without the premultiplied tables
    size_t lit = 0;
    for (size_t i = 3; i < im.rgba.size(); i += 4) lit += im.rgba[i] > 0.1f;
    EXPECT_GT(lit, 200u);
}

TEST(Plan, NoOverlapsAreSaid) {
    Scene s = build(R"({"data": {"cubes": {"count": 2, "size": 10, "gap": 1}}})");
    EXPECT_NE(s.plan.str().find("overlaps: none"), std::string::npos);
}

TEST(Plan, LabelInTwoTissuesIsAnError) {
    std::string dir = tu::temp_dir("plan2");
    tu::write_text(dir + "/s.json", R"({"data": {"ct": "phantom", "phantom": {"size": 48}},
      "tissues": [{"name": "a", "labels": [31], "transfer_function": "preset:ct-bone"},
                  {"name": "b", "labels": [31], "transfer_function": "preset:ct-bone"}]})");
    try {
        build_scene(parse_scene(dir + "/s.json"));
        FAIL() << "expected an error";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("label 31 is in two tissues"), std::string::npos) << e.what();
    }
}
