// Tissues may name their labels; names come from an ITK-SNAP label description file or a
// 3D Slicer colour table given as "label_names".
#include <gtest/gtest.h>

#include "loaders/image_io.h"
#include "plugin/base/error.h"
#include "tests/test_util.h"
#include "ui/scene/scene.h"

using namespace mvr;
namespace tu = mvr::testing;

TEST(LabelNames, TissuesByNameFromAnItkSnapFileAndASlicerTable) {
    PhantomOptions po;
    po.size = 40;
    Phantom ph = make_pelvis_phantom(po);
    std::string dir = tu::temp_dir("label_names");
    save_image(ph.ct, dir + "/ct.nii.gz");
    save_image(ph.labels, dir + "/labels.nii.gz");
    tu::write_text(dir + "/snap.txt",
                   "# ITK-SNAP Label Description File\n"
                   "    0     0    0    0        0  0  0    \"Clear Label\"\n"
                   "   34   230  220  200        1  1  1    \"left femur\"\n"
                   "   35   230  220  200        1  1  1    \"right femur\"\n");
    tu::write_text(dir + "/slicer.ctbl", "# Color table\n0 background 0 0 0 0\n41 bladder 200 200 60 255\n");
    for (const char* names : {"snap.txt", "slicer.ctbl"}) {
        std::string tissue = std::string(names) == "snap.txt"
                                 ? R"({"name": "femurs", "labels": ["left femur", "right femur"], "transfer_function": "preset:mvr-bone"})"
                                 : R"({"name": "bladder", "labels": ["bladder"], "transfer_function": "preset:mvr-organs"})";
        tu::write_text(dir + "/s.json", std::string(R"({"data": {"ct": "ct.nii.gz", "labels": "labels.nii.gz", "label_names": ")") +
                                            names + "\"},\n \"tissues\": [" + tissue + "]}");
        Scene s = build_scene(parse_scene(dir + "/s.json"));
        ASSERT_EQ(s.plan.volumes.size(), 1u) << names;
        std::vector<int> expect = std::string(names) == "snap.txt" ? std::vector<int>{34, 35} : std::vector<int>{41};
        EXPECT_EQ(s.plan.entries[0].labels, expect) << names;
        EXPECT_GT(s.plan.entries[0].label_voxels, 0u);
    }
    // An unknown name is an error naming the config line and the name.
    tu::write_text(dir + "/bad.json", "{\"data\": {\"ct\": \"ct.nii.gz\", \"labels\": \"labels.nii.gz\", \"label_names\": \"snap.txt\"},\n"
                                      " \"tissues\": [\n  {\"name\": \"x\", \"labels\": [\"middle femur\"], \"transfer_function\": \"preset:mvr-bone\"}]}");
    try {
        build_scene(parse_scene(dir + "/bad.json"));
        FAIL() << "expected an error";
    } catch (const Error& e) {
        std::string m = e.what();
        EXPECT_NE(m.find("bad.json:3:"), std::string::npos) << m;
        EXPECT_NE(m.find("middle femur"), std::string::npos) << m;
    }
}
