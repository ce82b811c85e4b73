#include "ui/viewer/view_model.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace mvr::viewer {

void ViewModel::reset(const std::vector<RenderVolume>& volumes, const RenderSettings& st,
                      const std::string& be, int bins) {
    base_ = volumes;
    settings = st;
    backend = be;
    explode = 0.0f;
    tissues.clear();
    Vec3 lo{0, 0, 0}, hi{0, 0, 0};
    for (size_t i = 0; i < base_.size(); ++i) {
        const RenderVolume& v = base_[i];
        TissueEdit t;
        t.name = v.name;
        Histogram h;
        if (bins > 0) h = tissue_histogram(v, bins);
        double a, b;
        v.tf.range(&a, &b);
        double dlo = bins > 0 ? std::min(h.data_lo, a) : a,
               dhi = bins > 0 ? std::max(h.data_hi, b) : b;
        if (bins > 0) h = tissue_histogram(v, bins, dlo, dhi);  // the editor's x axis
        t.hist = std::move(h);
        t.tf = TfEditModel(v.tf, dlo, dhi);
        tissues.push_back(std::move(t));
        Vec3 wlo, whi;
        v.world_bounds(&wlo, &whi);
        if (i == 0) {
            lo = wlo, hi = whi;
        } else {
            for (int k = 0; k < 3; ++k)
                lo[k] = std::min(lo[k], wlo[k]), hi[k] = std::max(hi[k], whi[k]);
        }
    }
    center_all_ = (lo + hi) * 0.5;
}

Vec3 ViewModel::center(size_t i) const {
    Vec3 lo, hi;
    base_[i].world_bounds(&lo, &hi);
    return (lo + hi) * 0.5;
}

Mat4 ViewModel::transform(size_t i) const {
    const TissueEdit& t = tissues[i];
    const Vec3 c = center(i);
    Vec3 move{t.translate[0], t.translate[1], t.translate[2]};
    move = move + (c - center_all_) * static_cast<double>(explode);
    Mat4 r = Mat4::rotate(t.rotate[2], {0, 0, 1}) * Mat4::rotate(t.rotate[1], {0, 1, 0}) *
             Mat4::rotate(t.rotate[0], {1, 0, 0});
    return Mat4::translate(move) * Mat4::translate(c) * r * Mat4::translate(-c) *
           base_[i].transform;
}

TransferFunction ViewModel::tf(size_t i) const {
    const TissueEdit& t = tissues[i];
    TransferFunction f = t.tf.tf();
    for (auto& p : f.opacity) p.a = std::clamp(p.a * t.opacity_scale, 0.0, 1.0);
    for (auto& p : f.color) {
        p.r = std::clamp(p.r * t.tint[0], 0.0, 1.0);
        p.g = std::clamp(p.g * t.tint[1], 0.0, 1.0);
        p.b = std::clamp(p.b * t.tint[2], 0.0, 1.0);
    }
    return f;
}

RenderVolume ViewModel::volume(size_t i) const {
    RenderVolume v = base_[i];
    v.transform = transform(i);
    v.tf = tf(i);
    return v;
}

std::vector<RenderVolume> ViewModel::visible_volumes() const {
    std::vector<RenderVolume> out;
    for (size_t i = 0; i < base_.size(); ++i)
        if (tissues[i].visible) out.push_back(volume(i));
    return out;
}

bool PanelState::operator==(const PanelState& o) const {
    if (tissues.size() != o.tissues.size() || explode != o.explode || backend != o.backend)
        return false;
    for (size_t i = 0; i < tissues.size(); ++i) {
        const Tissue &a = tissues[i], &b = o.tissues[i];
        if (a.visible != b.visible || a.opacity_scale != b.opacity_scale ||
            std::memcmp(a.tint, b.tint, sizeof a.tint) ||
            std::memcmp(a.translate, b.translate, sizeof a.translate) ||
            std::memcmp(a.rotate, b.rotate, sizeof a.rotate))
            return false;
    }
    const RenderSettings &x = settings, &y = o.settings;
    return x.sample_distance == y.sample_distance && x.subspace_length == y.subspace_length &&
           x.overlap == y.overlap && x.integrator == y.integrator &&
           x.termination == y.termination && x.tolerance == y.tolerance &&
           x.sample_array == y.sample_array;
}

PanelState ViewModel::panel() const {
    PanelState p;
    for (const auto& t : tissues) {
        PanelState::Tissue s;
        s.visible = t.visible;
        s.opacity_scale = t.opacity_scale;
        for (int k = 0; k < 3; ++k)
            s.tint[k] = t.tint[k], s.translate[k] = t.translate[k], s.rotate[k] = t.rotate[k];
        p.tissues.push_back(s);
    }
    p.explode = explode;
    p.settings = settings;
    p.backend = backend;
    return p;
}

void ViewModel::set_panel(const PanelState& p) {
    if (p.tissues.size() != tissues.size()) return;
    for (size_t i = 0; i < tissues.size(); ++i) {
        TissueEdit& t = tissues[i];
        const PanelState::Tissue& s = p.tissues[i];
        t.visible = s.visible;
        t.opacity_scale = s.opacity_scale;
        for (int k = 0; k < 3; ++k)
            t.tint[k] = s.tint[k], t.translate[k] = s.translate[k], t.rotate[k] = s.rotate[k];
    }
    explode = p.explode;
    settings = p.settings;
    backend = p.backend;
}

}  // namespace mvr::viewer
