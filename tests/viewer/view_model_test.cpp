// The panels' model (ui/viewer/view_model.h), the histogram and the replay format: no window.
#include "ui/viewer/view_model.h"

#include <gtest/gtest.h>

#include <memory>

#include "plugin/base/error.h"
#include "ui/viewer/histogram.h"
#include "ui/viewer/replay.h"

using namespace mvr;
using namespace mvr::viewer;

namespace {

// A 10^3 grid of value x + 10 y (so values 0..99), and two volumes on it: one crop box at
// the low corner, one at the high corner, the second with a mask of its x < 7 half.
std::vector<RenderVolume> two_boxes() {
    auto g = std::make_shared<Grid>();
    g->dims = {10, 10, 10};
    g->type = ScalarType::Float32;
    g->allocate();
    for (int k = 0; k < 10; ++k)
        for (int j = 0; j < 10; ++j)
            for (int i = 0; i < 10; ++i) g->set_stored(g->index(i, j, k), i + 10 * j);
    TransferFunction tf;
    tf.opacity = {{0, 0.2}, {99, 0.8}};
    tf.color = {{0, 0.5, 0.5, 0.5}};
    RenderVolume a, b;
    a.name = "a";
    a.grid = b.grid = g;
    a.tf = b.tf = tf;
    a.crop = {{0, 0, 0}, {3, 3, 3}};
    b.name = "b";
    b.crop = {{6, 6, 6}, {9, 9, 9}};
    auto mask = std::make_shared<std::vector<uint8_t>>(64, 0);
    for (int k = 0; k < 4; ++k)
        for (int j = 0; j < 4; ++j)
            for (int i = 0; i < 4; ++i) (*mask)[(k * 4 + j) * 4 + i] = (6 + i) < 7 ? 255 : 0;
    b.mask = mask;
    return {a, b};
}

}  // namespace

TEST(ViewerModel, ExplodeMovesTissuesApartAndTogether) {
    ViewModel m;
    m.reset(two_boxes(), RenderSettings{}, "cpu", 0);
    ASSERT_EQ(m.size(), 2u);
    const Vec3 c0 = m.center(0), c1 = m.center(1), ca = m.center_all();
    auto moved = [&](size_t i) { return m.transform(i).point(m.center(i)); };
    // As loaded: nothing moves.
    EXPECT_NEAR(length(moved(0) - c0), 0, 1e-12);
    // Apart: each centre twice as far from the common centre.
    m.explode = 1.0f;
    EXPECT_NEAR(length((moved(0) - ca) - (c0 - ca) * 2.0), 0, 1e-9);
    EXPECT_NEAR(length((moved(1) - ca) - (c1 - ca) * 2.0), 0, 1e-9);
    // Together: both centres on the common centre (the volumes overlap).
    m.explode = -1.0f;
    EXPECT_NEAR(length(moved(0) - ca), 0, 1e-9);
    EXPECT_NEAR(length(moved(1) - ca), 0, 1e-9);
    EXPECT_TRUE(volumes_overlap(m.volume(0), m.volume(1)));
    m.explode = 0.0f;
    EXPECT_FALSE(volumes_overlap(m.volume(0), m.volume(1)));
}

TEST(ViewerModel, RotateAboutTheTissueCentreAndTranslate) {
    ViewModel m;
    m.reset(two_boxes(), RenderSettings{}, "cpu", 0);
    m.tissues[0].rotate[2] = 90;
    const Vec3 c = m.center(0);
    EXPECT_NEAR(length(m.transform(0).point(c) - c), 0, 1e-9);  // the centre stays
    Vec3 p = c + Vec3{1, 0, 0};
    EXPECT_NEAR(length(m.transform(0).point(p) - (c + Vec3{0, 1, 0})), 0, 1e-9);
    m.tissues[0].translate[0] = 5;
    EXPECT_NEAR(length(m.transform(0).point(c) - (c + Vec3{5, 0, 0})), 0, 1e-9);
}

TEST(ViewerModel, OpacityScaleTintAndVisibility) {
    ViewModel m;
    m.reset(two_boxes(), RenderSettings{}, "cpu", 0);
    m.tissues[1].opacity_scale = 2.0f;
    m.tissues[1].tint[0] = 0.5f;
    TransferFunction f = m.tf(1);
    EXPECT_DOUBLE_EQ(f.opacity[0].a, 0.4);
    EXPECT_DOUBLE_EQ(f.opacity[1].a, 1.0);  // 1.6 clamped
    EXPECT_DOUBLE_EQ(f.color[0].r, 0.25);
    EXPECT_DOUBLE_EQ(f.color[0].g, 0.5);
    // The editor's own function is untouched by the scale and tint.
    EXPECT_DOUBLE_EQ(m.tissues[1].tf.tf().opacity[1].a, 0.8);
    m.tissues[0].visible = false;
    auto v = m.visible_volumes();
    ASSERT_EQ(v.size(), 1u);
    EXPECT_EQ(v[0].name, "b");
}

TEST(ViewerModel, HistogramCountsTheMaskOnly) {
    auto vols = two_boxes();
    Histogram a = tissue_histogram(vols[0], 100, 0, 100);
    EXPECT_EQ(a.voxels, 64u);  // no mask: the whole crop box
    double sum = 0;
    for (double c : a.counts) sum += c;
    EXPECT_EQ(sum, 64);
    EXPECT_EQ(a.counts[0], 4);   // value 0 at (0, 0, k), k = 0..3
    EXPECT_EQ(a.counts[33], 4);  // the largest value, 3 + 10 * 3
    EXPECT_FLOAT_EQ(a.log_norm[0], 1.0f);
    // The masked box: only x = 6 (values 66, 76, 86, 96), 16 voxels.
    Histogram b = tissue_histogram(vols[1], 100, 0, 100);
    EXPECT_EQ(b.voxels, 16u);
    EXPECT_EQ(b.counts[66] + b.counts[76] + b.counts[86] + b.counts[96], 16);
    EXPECT_DOUBLE_EQ(b.data_lo, 66);
    EXPECT_DOUBLE_EQ(b.data_hi, 96);
    // Automatic range: the values inside the mask, the largest counted.
    Histogram c = tissue_histogram(vols[1], 4);
    EXPECT_DOUBLE_EQ(c.lo, 66);
    EXPECT_DOUBLE_EQ(c.hi, 96);
    EXPECT_EQ(c.counts[0] + c.counts[1] + c.counts[2] + c.counts[3], 16);
    EXPECT_EQ(c.counts[3], 4);
}

TEST(ViewerReplay, ParsesAndSortsAndNamesBadLines) {
    auto ev = parse_replay(
        "# c\n3 key f2\n1 mouse 10 20 1  # down\n\n2 wheel -1\n2 do toggle bone\n", "r");
    ASSERT_EQ(ev.size(), 4u);
    EXPECT_EQ(ev[0].kind, "mouse");
    EXPECT_EQ(ev[0].buttons, 1);
    EXPECT_DOUBLE_EQ(ev[0].y, 20);
    EXPECT_EQ(ev[1].kind, "wheel");
    EXPECT_EQ(ev[2].kind, "do");  // same frame: file order kept
    EXPECT_EQ(ev[2].args[1], "bone");
    EXPECT_EQ(ev[3].args[0], "f2");
    EXPECT_EQ(format_event(ev[0]), "1 mouse 10 20 1");
    auto expect_error = [](const std::string& text, const std::string& what) {
        try {
            parse_replay(text, "s.replay");
            ADD_FAILURE() << "no error for " << text;
        } catch (const Error& e) {
            EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
        }
    };
    expect_error("1 mouse 1 2\n", "s.replay:1");
    expect_error("\n-1 wheel 1\n", "s.replay:2");
    expect_error("1 mouse 1 2 9\n", "BUTTONS");
    expect_error("1 key a alt\n", "modifier");
    expect_error("x key a\n", "FRAME");
    expect_error("1\n", "expected");
    expect_error("1 fly away\n", "unknown event");
}

TEST(ViewerModel, PanelStateRoundTrip) {
    ViewModel m;
    m.reset(two_boxes(), RenderSettings{}, "cpu", 0);
    const PanelState p0 = m.panel();
    m.tissues[1].visible = false;
    m.tissues[0].rotate[1] = 12;
    m.explode = 0.5f;
    m.settings.subspace_length = 7;
    const PanelState p1 = m.panel();
    EXPECT_NE(p0, p1);
    m.set_panel(p0);
    EXPECT_EQ(m.panel(), p0);
    EXPECT_TRUE(m.tissues[1].visible);
    EXPECT_EQ(m.settings.subspace_length, 32);
    m.set_panel(p1);
    EXPECT_EQ(m.panel(), p1);
    PanelState other = p1;
    other.tissues.pop_back();  // another scene's state is refused
    m.set_panel(other);
    EXPECT_EQ(m.panel(), p1);
}
