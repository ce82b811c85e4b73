#include "ui/viewer/tf_edit.h"

#include <algorithm>
#include <cmath>

#include "plugin/base/error.h"
#include "plugin/base/json.h"
#include "transfer_functions/tf_io.h"

namespace mvr::viewer {

namespace {

double clamp01(double v) { return std::isfinite(v) ? std::clamp(v, 0.0, 1.0) : 0.0; }

}  // namespace

TfEditModel::TfEditModel(TransferFunction tf, double lo, double hi) : tf_(std::move(tf)) {
    lo_ = std::min(lo, hi);
    hi_ = std::max(lo, hi);
    if (!(hi_ > lo_)) hi_ = lo_ + 1;
    if (tf_.opacity.empty()) tf_.opacity = {{lo_, 0.0}, {hi_, 1.0}};
    if (tf_.color.empty()) tf_.color = {{lo_, 1, 1, 1}};
    widen(tf_);
}

void TfEditModel::widen(const TransferFunction& tf) {
    double a, b;
    tf.range(&a, &b);
    if (std::isfinite(a)) lo_ = std::min(lo_, a);
    if (std::isfinite(b)) hi_ = std::max(hi_, b);
}

double TfEditModel::clamp_x(double x) const {
    if (!std::isfinite(x)) return lo_;
    return std::clamp(x, lo_, hi_);
}

void TfEditModel::before_edit() {
    if (depth_ > 0) {
        if (group_pushed_) return;
        group_pushed_ = true;
    }
    undo_.push_back(tf_);
    if (undo_.size() > kMaxUndo) undo_.erase(undo_.begin());
    redo_.clear();
    ++edits_;
}

void TfEditModel::begin() {
    if (depth_++ == 0) group_pushed_ = false;
}

void TfEditModel::end() {
    if (depth_ == 0) return;
    if (--depth_ > 0) return;
    // A drag that ended where it began leaves no step.
    if (group_pushed_ && !undo_.empty() && undo_.back().cache_key() == tf_.cache_key()) {
        undo_.pop_back();
        --edits_;
    }
    group_pushed_ = false;
}

bool TfEditModel::undo() {
    if (undo_.empty()) return false;
    redo_.push_back(tf_);
    tf_ = undo_.back();
    undo_.pop_back();
    changed();
    return true;
}

bool TfEditModel::redo() {
    if (redo_.empty()) return false;
    undo_.push_back(tf_);
    tf_ = redo_.back();
    redo_.pop_back();
    changed();
    return true;
}

// ---- opacity ------------------------------------------------------------------------------

int TfEditModel::add_opacity(double x, double a) {
    x = clamp_x(x);
    before_edit();
    auto& p = tf_.opacity;
    // After the points of equal x, so that a click on a step adds to its upper side.
    auto it = std::upper_bound(p.begin(), p.end(), x,
                               [](double v, const OpacityPoint& q) { return v < q.x; });
    it = p.insert(it, {x, clamp01(a)});
    changed();
    return static_cast<int>(it - p.begin());
}

int TfEditModel::move_opacity(int i, double x, double a) {
    auto& p = tf_.opacity;
    if (i < 0 || i >= static_cast<int>(p.size())) return -1;
    double xlo = i > 0 ? p[i - 1].x : lo_;
    double xhi = i + 1 < static_cast<int>(p.size()) ? p[i + 1].x : hi_;
    double nx = std::isfinite(x) ? std::clamp(x, xlo, xhi) : p[i].x;
    double na = clamp01(a);
    if (nx == p[i].x && na == p[i].a) return i;
    before_edit();
    p[i] = {nx, na};
    changed();
    return i;
}

bool TfEditModel::delete_opacity(int i) {
    auto& p = tf_.opacity;
    if (i < 0 || i >= static_cast<int>(p.size()) || p.size() <= 1) return false;
    before_edit();
    p.erase(p.begin() + i);
    changed();
    return true;
}

int TfEditModel::find_opacity(double x, double a, double rx, double ra) const {
    int best = -1;
    double best_d = 2.0;
    for (size_t i = 0; i < tf_.opacity.size(); ++i) {
        double dx = (tf_.opacity[i].x - x) / rx, da = (tf_.opacity[i].a - a) / ra;
        double d = dx * dx + da * da;
        if (d <= 1.0 && d < best_d) best = static_cast<int>(i), best_d = d;
    }
    return best;
}

// ---- colour -------------------------------------------------------------------------------

int TfEditModel::add_color(double x, double r, double g, double b) {
    x = clamp_x(x);
    before_edit();
    auto& p = tf_.color;
    auto it = std::upper_bound(p.begin(), p.end(), x,
                               [](double v, const ColorPoint& q) { return v < q.x; });
    it = p.insert(it, {x, clamp01(r), clamp01(g), clamp01(b)});
    changed();
    return static_cast<int>(it - p.begin());
}

int TfEditModel::add_color_at(double x) {
    Rgb c = tf_.color_at(clamp_x(x));
    return add_color(x, c.r, c.g, c.b);
}

int TfEditModel::move_color(int i, double x) {
    auto& p = tf_.color;
    if (i < 0 || i >= static_cast<int>(p.size())) return -1;
    double xlo = i > 0 ? p[i - 1].x : lo_;
    double xhi = i + 1 < static_cast<int>(p.size()) ? p[i + 1].x : hi_;
    double nx = std::isfinite(x) ? std::clamp(x, xlo, xhi) : p[i].x;
    if (nx == p[i].x) return i;
    before_edit();
    p[i].x = nx;
    changed();
    return i;
}

bool TfEditModel::set_color(int i, double r, double g, double b) {
    auto& p = tf_.color;
    if (i < 0 || i >= static_cast<int>(p.size())) return false;
    ColorPoint n{p[i].x, clamp01(r), clamp01(g), clamp01(b)};
    if (n.r == p[i].r && n.g == p[i].g && n.b == p[i].b) return true;
    before_edit();
    p[i] = n;
    changed();
    return true;
}

bool TfEditModel::delete_color(int i) {
    auto& p = tf_.color;
    if (i < 0 || i >= static_cast<int>(p.size()) || p.size() <= 1) return false;
    before_edit();
    p.erase(p.begin() + i);
    changed();
    return true;
}

int TfEditModel::find_color(double x, double rx) const {
    int best = -1;
    double best_d = rx;
    for (size_t i = 0; i < tf_.color.size(); ++i) {
        double d = std::fabs(tf_.color[i].x - x);
        if (d <= best_d) best = static_cast<int>(i), best_d = d;
    }
    return best;
}

// ---- whole function -------------------------------------------------------------------------

void TfEditModel::window_level_from(const TransferFunction& base, double shift, double scale) {
    if (!std::isfinite(shift)) shift = 0;
    scale = std::isfinite(scale) ? std::clamp(scale, 1e-3, 1e3) : 1.0;
    double a, b;
    base.range(&a, &b);
    const double c = 0.5 * (a + b);
    TransferFunction out = base;
    // Monotone in x, so the order is kept; clamping keeps it too (equal x at the ends).
    for (auto& p : out.opacity) p.x = clamp_x(c + (p.x - c) * scale + shift);
    for (auto& p : out.color) p.x = clamp_x(c + (p.x - c) * scale + shift);
    if (out.cache_key() == tf_.cache_key()) return;
    before_edit();
    tf_ = std::move(out);
    changed();
}

void TfEditModel::window_level(double shift, double scale) {
    TransferFunction base = tf_;
    window_level_from(base, shift, scale);
}

void TfEditModel::scale_opacity(double s) {
    TransferFunction out = tf_;
    for (auto& p : out.opacity) p.a = clamp01(p.a * s);
    if (out.cache_key() == tf_.cache_key()) return;
    before_edit();
    tf_ = std::move(out);
    changed();
}

void TfEditModel::set(const TransferFunction& tf) {
    tf.validate(tf.name.empty() ? "transfer function" : tf.name);
    before_edit();
    tf_ = tf;
    widen(tf_);
    changed();
}

// ---- files ----------------------------------------------------------------------------------

std::string TfEditModel::to_json() const { return json::dump(transfer_function_to_json(tf_)); }

void TfEditModel::from_json(const std::string& text, const std::string& file) {
    TransferFunction tf = transfer_function_from_json(json::parse(text, file), file);
    set(tf);
}

void TfEditModel::load(const std::string& path, std::vector<std::string>* notes) {
    TfImport im = import_transfer_function(path);
    set(im.tf);
    if (notes) *notes = im.notes;
}

void TfEditModel::save(const std::string& path, bool overwrite) const {
    save_transfer_function(tf_, path, overwrite);
}

}  // namespace mvr::viewer
