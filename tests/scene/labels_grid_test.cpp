// A label map on another grid than its CT is resampled onto the CT grid through world space
// (nearest neighbour), and the plan says so: nothing is silently misaligned.
#include <gtest/gtest.h>

#include "loaders/image_io.h"
#include "tests/test_util.h"
#include "ui/scene/scene.h"

using namespace mvr;
namespace tu = mvr::testing;

TEST(LabelGrid, LabelsOnACoarserGridAreResampled) {
    PhantomOptions po;
    po.size = 48;
    Phantom ph = make_pelvis_phantom(po);
    std::string dir = tu::temp_dir("labelgrid");
    save_image(ph.ct, dir + "/ct.nii.gz");
    // The same labels on a grid with twice the spacing (every second voxel): world positions
    // of its voxel centres coincide with every second CT voxel.
    Grid coarse;
    coarse.dims = {(ph.labels.dims[0] + 1) / 2, (ph.labels.dims[1] + 1) / 2, (ph.labels.dims[2] + 1) / 2};
    coarse.type = ScalarType::UInt8;
    coarse.index_to_world = ph.labels.index_to_world * Mat4::scale({2, 2, 2});
    coarse.allocate();
    for (int k = 0; k < coarse.dims[2]; ++k)
        for (int j = 0; j < coarse.dims[1]; ++j)
            for (int i = 0; i < coarse.dims[0]; ++i)
                coarse.as<uint8_t>()[coarse.index(i, j, k)] =
                    ph.labels.as<uint8_t>()[ph.labels.index(2 * i, 2 * j, 2 * k)];
    save_image(coarse, dir + "/labels.nii.gz");
    tu::write_text(dir + "/s.json", R"({
  "data": {"ct": "ct.nii.gz", "labels": "labels.nii.gz"},
  "tissues": [{"name": "bone", "labels": [31, 32, 33, 34, 35, 36, 37], "transfer_function": "preset:mvr-bone"}]
})");
    Scene s = build_scene(parse_scene(dir + "/s.json"));
    std::string plan = s.plan.str();
    EXPECT_NE(plan.find("resampled onto the CT grid"), std::string::npos) << plan;
    ASSERT_EQ(s.plan.volumes.size(), 1u);
    const RenderVolume& v = s.plan.volumes[0];
    // Spot checks: CT voxels at even indices carry exactly the coarse label.
    auto s3 = v.crop.size();
    int checked = 0;
    for (int k = v.crop.lo[2]; k <= v.crop.hi[2]; k += 2)
        for (int j = v.crop.lo[1] + (v.crop.lo[1] & 1); j <= v.crop.hi[1]; j += 2)
            for (int i = v.crop.lo[0] + (v.crop.lo[0] & 1); i <= v.crop.hi[0]; i += 2) {
                if (k & 1) continue;
                uint8_t lab = coarse.as<uint8_t>()[coarse.index(i / 2, j / 2, k / 2)];
                bool bone = lab >= 31 && lab <= 37;
                uint8_t m = (*v.mask)[(static_cast<size_t>(k - v.crop.lo[2]) * s3[1] + (j - v.crop.lo[1])) * s3[0] + (i - v.crop.lo[0])];
                ASSERT_EQ(m == 255, bone) << i << "," << j << "," << k;
                ++checked;
            }
    EXPECT_GT(checked, 100);
}

TEST(LabelGrid, SameGridIsNotResampled) {
    PhantomOptions po;
    po.size = 40;
    Phantom ph = make_pelvis_phantom(po);
    std::string dir = tu::temp_dir("labelgrid_same");
    save_image(ph.ct, dir + "/ct.nrrd");
    save_image(ph.labels, dir + "/labels.nrrd");
    tu::write_text(dir + "/s.json", R"({
  "data": {"ct": "ct.nrrd", "labels": "labels.nrrd"},
  "tissues": [{"name": "organs", "labels": [41, 42, 43], "transfer_function": "preset:mvr-organs"}]
})");
    Scene s = build_scene(parse_scene(dir + "/s.json"));
    EXPECT_EQ(s.plan.str().find("resampled"), std::string::npos);
    EXPECT_EQ(s.plan.volumes.size(), 1u);
}
