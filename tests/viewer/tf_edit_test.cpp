// The TF editor's model (ui/viewer/tf_edit.h): insert, move, delete, clamp, keep sorted,
// window/level, undo/redo, JSON round trip. No window.
#include "ui/viewer/tf_edit.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "plugin/base/error.h"
#include "tests/test_util.h"
#include "transfer_functions/tf_io.h"

namespace tu = mvr::testing;
using mvr::TransferFunction;
using mvr::viewer::TfEditModel;

namespace {

TransferFunction ramp() {
    TransferFunction tf;
    tf.name = "ramp";
    tf.opacity = {{0, 0.0}, {100, 0.5}, {200, 1.0}};
    tf.color = {{0, 1, 0, 0}, {200, 0, 0, 1}};
    return tf;
}

bool sorted(const TransferFunction& tf) {
    for (size_t i = 1; i < tf.opacity.size(); ++i)
        if (tf.opacity[i].x < tf.opacity[i - 1].x) return false;
    for (size_t i = 1; i < tf.color.size(); ++i)
        if (tf.color[i].x < tf.color[i - 1].x) return false;
    return true;
}

}  // namespace

TEST(ViewerTfEdit, InsertKeepsSortedAndClamps) {
    TfEditModel m(ramp(), -100, 300);
    int i = m.add_opacity(150, 0.25);
    EXPECT_EQ(i, 2);
    ASSERT_EQ(m.tf().opacity.size(), 4u);
    EXPECT_DOUBLE_EQ(m.tf().opacity[2].x, 150);
    EXPECT_DOUBLE_EQ(m.tf().opacity[2].a, 0.25);
    // Outside the domain and above 1: clamped.
    i = m.add_opacity(1000, 7);
    EXPECT_EQ(i, 4);
    EXPECT_DOUBLE_EQ(m.tf().opacity[4].x, 300);
    EXPECT_DOUBLE_EQ(m.tf().opacity[4].a, 1.0);
    i = m.add_opacity(-1e9, -1);
    EXPECT_EQ(i, 0);
    EXPECT_DOUBLE_EQ(m.tf().opacity[0].x, -100);
    EXPECT_DOUBLE_EQ(m.tf().opacity[0].a, 0.0);
    EXPECT_TRUE(sorted(m.tf()));
    EXPECT_NO_THROW(m.tf().validate("model"));
    // NaN input gives a defined point, never a NaN in the function.
    m.add_opacity(NAN, NAN);
    for (const auto& p : m.tf().opacity) EXPECT_TRUE(std::isfinite(p.x) && std::isfinite(p.a));
}

TEST(ViewerTfEdit, MoveStaysBetweenNeighbours) {
    TfEditModel m(ramp(), 0, 200);
    // Dragging the middle point past its right neighbour stops at it (order kept).
    EXPECT_EQ(m.move_opacity(1, 500, 0.8), 1);
    EXPECT_DOUBLE_EQ(m.tf().opacity[1].x, 200);
    EXPECT_DOUBLE_EQ(m.tf().opacity[1].a, 0.8);
    EXPECT_EQ(m.move_opacity(1, -50, 2.0), 1);
    EXPECT_DOUBLE_EQ(m.tf().opacity[1].x, 0);
    EXPECT_DOUBLE_EQ(m.tf().opacity[1].a, 1.0);
    EXPECT_EQ(m.move_opacity(1, 60, 0.3), 1);
    EXPECT_DOUBLE_EQ(m.tf().opacity[1].x, 60);
    EXPECT_TRUE(sorted(m.tf()));
    EXPECT_EQ(m.move_opacity(7, 1, 1), -1);
    EXPECT_EQ(m.move_opacity(-1, 1, 1), -1);
}

TEST(ViewerTfEdit, DeleteKeepsOnePoint) {
    TfEditModel m(ramp(), 0, 200);
    EXPECT_TRUE(m.delete_opacity(1));
    EXPECT_TRUE(m.delete_opacity(0));
    EXPECT_FALSE(m.delete_opacity(0));  // the last one stays
    EXPECT_EQ(m.tf().opacity.size(), 1u);
    EXPECT_FALSE(m.delete_opacity(5));
    EXPECT_TRUE(m.delete_color(0));
    EXPECT_FALSE(m.delete_color(0));
    EXPECT_NO_THROW(m.tf().validate("model"));
}

TEST(ViewerTfEdit, FindNearestPoint) {
    TfEditModel m(ramp(), 0, 200);
    EXPECT_EQ(m.find_opacity(102, 0.51, 5, 0.05), 1);
    EXPECT_EQ(m.find_opacity(150, 0.75, 5, 0.05), -1);
    EXPECT_EQ(m.find_color(195, 10), 1);
    EXPECT_EQ(m.find_color(100, 10), -1);
}

TEST(ViewerTfEdit, ColourStops) {
    TfEditModel m(ramp(), 0, 200);
    int i = m.add_color_at(100);  // the colour the function has there
    EXPECT_EQ(i, 1);
    EXPECT_NEAR(m.tf().color[1].r, 0.5, 1e-12);
    EXPECT_NEAR(m.tf().color[1].b, 0.5, 1e-12);
    EXPECT_TRUE(m.set_color(1, 0.2, 2.0, -1));  // clamped
    EXPECT_DOUBLE_EQ(m.tf().color[1].g, 1.0);
    EXPECT_DOUBLE_EQ(m.tf().color[1].b, 0.0);
    EXPECT_EQ(m.move_color(1, 500), 1);  // stops at the right neighbour
    EXPECT_DOUBLE_EQ(m.tf().color[1].x, 200);
    EXPECT_FALSE(m.set_color(9, 0, 0, 0));
    EXPECT_TRUE(sorted(m.tf()));
}

TEST(ViewerTfEdit, WindowLevel) {
    TfEditModel m(ramp(), -1000, 1000);
    // Range 0..200, centre 100: scale 2 about the centre, then shift 50.
    m.window_level(50, 2.0);
    EXPECT_DOUBLE_EQ(m.tf().opacity[0].x, -50);
    EXPECT_DOUBLE_EQ(m.tf().opacity[1].x, 150);
    EXPECT_DOUBLE_EQ(m.tf().opacity[2].x, 350);
    EXPECT_DOUBLE_EQ(m.tf().color[1].x, 350);
    EXPECT_DOUBLE_EQ(m.tf().opacity[1].a, 0.5);  // opacities untouched
    // A drag: shift/scale from the function at the start, not compounded per frame.
    TransferFunction base = m.tf();
    m.begin();
    for (int k = 1; k <= 10; ++k) m.window_level_from(base, 10.0 * k, 1.0);
    m.end();
    EXPECT_DOUBLE_EQ(m.tf().opacity[0].x, 50);
    EXPECT_EQ(m.undo_depth(), 2u);  // the first window/level and the drag
    // Leaving the domain clamps (points may meet: a step), never unsorts.
    m.window_level(5000, 1.0);
    for (const auto& p : m.tf().opacity) EXPECT_LE(p.x, 1000);
    EXPECT_TRUE(sorted(m.tf()));
    m.window_level(0, 0.0);  // scale clamped to 1e-3, not 0
    EXPECT_NO_THROW(m.tf().validate("model"));
}

TEST(ViewerTfEdit, UndoRedo) {
    TfEditModel m(ramp(), 0, 200);
    const std::string k0 = m.tf().cache_key();
    EXPECT_FALSE(m.can_undo());
    m.add_opacity(50, 0.1);
    const std::string k1 = m.tf().cache_key();
    // A drag of many moves is one step.
    m.begin();
    for (int s = 0; s < 20; ++s) m.move_opacity(1, 50 + s, 0.1 + s * 0.01);
    m.end();
    const std::string k2 = m.tf().cache_key();
    EXPECT_EQ(m.undo_depth(), 2u);
    // A group that changed nothing leaves no step.
    m.begin();
    m.move_opacity(1, m.tf().opacity[1].x, m.tf().opacity[1].a);
    m.end();
    EXPECT_EQ(m.undo_depth(), 2u);
    int rev = m.revision();
    EXPECT_TRUE(m.undo());
    EXPECT_GT(m.revision(), rev);
    EXPECT_EQ(m.tf().cache_key(), k1);
    EXPECT_TRUE(m.undo());
    EXPECT_EQ(m.tf().cache_key(), k0);
    EXPECT_FALSE(m.undo());
    EXPECT_TRUE(m.redo());
    EXPECT_TRUE(m.redo());
    EXPECT_EQ(m.tf().cache_key(), k2);
    EXPECT_FALSE(m.redo());
    // A new edit after an undo drops the redo branch.
    m.undo();
    m.delete_opacity(0);
    EXPECT_FALSE(m.can_redo());
    // The history is bounded.
    for (size_t s = 0; s < TfEditModel::kMaxUndo + 50; ++s) m.scale_opacity(s % 2 ? 0.5 : 2.0);
    EXPECT_EQ(m.undo_depth(), TfEditModel::kMaxUndo);
}

TEST(ViewerTfEdit, JsonRoundTrip) {
    TfEditModel m(ramp(), 0, 200);
    m.add_opacity(33.25, 0.125);
    m.add_color(77.5, 0.1, 0.2, 0.3);
    const std::string text = m.to_json();
    TfEditModel n(TransferFunction{}, 0, 1);
    n.from_json(text, "roundtrip.json");
    EXPECT_EQ(n.tf().cache_key(), m.tf().cache_key());
    EXPECT_TRUE(n.can_undo());  // loading is an undoable step
    // Files: save refuses to overwrite unless asked; load reads it back.
    std::string dir = tu::temp_dir("viewer_tf");
    std::string path = dir + "/tf.json";
    m.save(path, false);
    EXPECT_THROW(m.save(path, false), mvr::Error);
    EXPECT_NO_THROW(m.save(path, true));
    TfEditModel o(TransferFunction{}, 0, 1);
    o.load(path);
    EXPECT_EQ(o.tf().cache_key(), m.tf().cache_key());
}

TEST(ViewerTfEdit, BadJsonChangesNothingAndNamesFileAndLine) {
    TfEditModel m(ramp(), 0, 200);
    const std::string before = m.tf().cache_key();
    const std::string bad = "{\n  \"opacity\": [[0, 0.5],\n    [10, 1.5]]\n}\n";
    try {
        m.from_json(bad, "bad.json");
        FAIL() << "no error";
    } catch (const mvr::Error& e) {
        std::string w = e.what();
        EXPECT_NE(w.find("bad.json:3"), std::string::npos) << w;
    }
    EXPECT_EQ(m.tf().cache_key(), before);
    EXPECT_FALSE(m.can_undo());
    EXPECT_THROW(m.load("/nonexistent/tf.json"), mvr::Error);
    EXPECT_EQ(m.tf().cache_key(), before);
}

TEST(ViewerTfEdit, EditsCountStepsNotUndos) {
    TfEditModel m(ramp(), 0, 200);
    EXPECT_EQ(m.edits(), 0);
    m.add_opacity(50, 0.1);
    m.begin();
    m.move_opacity(1, 60, 0.2);
    m.move_opacity(1, 70, 0.3);
    m.end();
    EXPECT_EQ(m.edits(), 2);
    m.begin();  // a group that changes nothing
    m.move_opacity(1, 70, 0.3);
    m.end();
    EXPECT_EQ(m.edits(), 2);
    m.undo();
    m.redo();
    EXPECT_EQ(m.edits(), 2);
}
