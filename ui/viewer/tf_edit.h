// The transfer-function editor's model: one TransferFunction being edited, with the edits the
// viewer's TF editor offers (opacity points and colour stops added, moved, deleted; the whole
// function shifted and scaled as a window/level), undo and redo, and JSON in and out. No VTK,
// no ImGui: the editor panel calls these and the tests do too.
//
// Invariants after every edit: opacity and colour points sorted by x (equal x allowed: a step),
// x inside the domain, opacity and colour components in [0, 1], at least one opacity point and
// one colour point (the last one cannot be deleted), so tf() always passes
// TransferFunction::validate().
#pragma once

#include <string>
#include <vector>

#include "transfer_functions/transfer_function.h"

namespace mvr::viewer {

class TfEditModel {
  public:
    TfEditModel() = default;
    // `lo`..`hi`: the scalar domain points are kept in (the editor's x axis); widened to
    // include the function's own points.
    TfEditModel(TransferFunction tf, double lo, double hi);

    const TransferFunction& tf() const { return tf_; }
    double lo() const { return lo_; }
    double hi() const { return hi_; }
    // Counts every change (edits, undo, redo, set): a renderer compares it with the last
    // revision it drew.
    int revision() const { return revision_; }

    // ---- opacity points: return the point's index after the edit (-1 when refused) -----------
    int add_opacity(double x, double a);
    // Moves point i; x is clamped between its neighbours (the order never changes during a
    // drag) and to the domain, a to [0, 1].
    int move_opacity(int i, double x, double a);
    bool delete_opacity(int i);  // refuses the last point
    // The opacity point within `rx` (x units) and `ra` (opacity) of (x, a), nearest; -1: none.
    int find_opacity(double x, double a, double rx, double ra) const;

    // ---- colour stops ----------------------------------------------------------------------
    int add_color(double x, double r, double g, double b);
    // A stop at x with the colour the function has there now (a click on the colour bar).
    int add_color_at(double x);
    int move_color(int i, double x);
    bool set_color(int i, double r, double g, double b);
    bool delete_color(int i);
    int find_color(double x, double rx) const;

    // ---- the whole function ----------------------------------------------------------------
    // Window/level: every x (opacity and colour) becomes c + (x - c) * scale + shift, c the
    // centre of the function's range; scale in [1e-3, 1e3]. Points leaving the domain are
    // clamped to it (so they may meet: a step).
    void window_level(double shift, double scale);
    // The same applied to `base` (the function when a drag started), so that a drag is
    // shift/scale from where it began, not compounded frame by frame.
    void window_level_from(const TransferFunction& base, double shift, double scale);
    // Every opacity times `s` (clamped to [0, 1]).
    void scale_opacity(double s);
    // Replaces the function (a preset, a loaded file); the domain widens to its points.
    void set(const TransferFunction& tf);

    // ---- undo / redo -------------------------------------------------------------------------
    // Edits between begin() and end() form one undo step (a drag); an edit outside is its own
    // step. A group that changed nothing leaves no step.
    void begin();
    void end();
    bool can_undo() const { return !undo_.empty(); }
    bool can_redo() const { return !redo_.empty(); }
    bool undo();
    bool redo();
    size_t undo_depth() const { return undo_.size(); }
    // Undo steps made so far (net: a group that changed nothing does not count); undo and redo
    // leave it alone, so a viewer can tell a new edit from an undo.
    long edits() const { return edits_; }
    static constexpr size_t kMaxUndo = 256;

    // ---- files -------------------------------------------------------------------------------
    // mvr's TF JSON (transfer_functions/tf_io.h).
    std::string to_json() const;
    // Parses mvr TF JSON (errors: mvr::Error "file:line: ..."); on success replaces the
    // function as one undo step, on failure leaves everything as it was.
    void from_json(const std::string& text, const std::string& file);
    // Any format import_transfer_function reads (mvr JSON, ParaView JSON, Slicer .vp); notes
    // (approximations) go to `notes`. Throws mvr::Error and changes nothing on failure.
    void load(const std::string& path, std::vector<std::string>* notes = nullptr);
    // Writes mvr JSON atomically; refuses an existing file unless `overwrite`.
    void save(const std::string& path, bool overwrite) const;

  private:
    void before_edit();  // snapshot for undo
    void changed() { ++revision_; }
    void widen(const TransferFunction& tf);
    double clamp_x(double x) const;

    TransferFunction tf_;
    double lo_ = 0, hi_ = 1;
    int revision_ = 0;
    long edits_ = 0;
    int depth_ = 0;
    bool group_pushed_ = false;
    std::vector<TransferFunction> undo_, redo_;
};

}  // namespace mvr::viewer
