#include "plugin/core/render_settings.h"

#include <cmath>
#include <cstdio>

#include "plugin/base/error.h"

namespace mvr {

const char* overlap_name(OverlapMode m) {
    switch (m) {
        case OverlapMode::Sequential: return "sequential";
        case OverlapMode::Weighted: return "weighted";
        case OverlapMode::Extinction: return "extinction";
    }
    return "?";
}

const char* integrator_name(Integrator i) {
    switch (i) {
        case Integrator::Exponential: return "exponential";
        case Integrator::Preintegrated: return "preintegrated";
        case Integrator::Trapezoid: return "trapezoid";
        case Integrator::Adaptive: return "adaptive";
    }
    return "?";
}

bool parse_integrator(const std::string& s, Integrator* out) {
    for (Integrator i : {Integrator::Exponential, Integrator::Preintegrated, Integrator::Trapezoid,
                         Integrator::Adaptive})
        if (s == integrator_name(i)) {
            *out = i;
            return true;
        }
    return false;
}

bool parse_overlap(const std::string& s, OverlapMode* out) {
    for (OverlapMode m : {OverlapMode::Sequential, OverlapMode::Weighted, OverlapMode::Extinction})
        if (s == overlap_name(m)) {
            *out = m;
            return true;
        }
    return false;
}

namespace {

std::string got(double v) {
    char buf[48];
    std::snprintf(buf, sizeof buf, ", got %.10g", v);
    return buf;
}

std::optional<RenderSettings::Problem> int_range(const char* key, int v, int lo, int hi) {
    if (v >= lo && v <= hi) return std::nullopt;
    return RenderSettings::Problem{
        key, "must be an integer in " + std::to_string(lo) + ".." + std::to_string(hi) + got(v)};
}

}  // namespace

std::optional<RenderSettings::Problem> RenderSettings::problem() const {
    using L = SettingLimits;
    if (width < 1 || height < 1 || width > L::kMaxImageSize || height > L::kMaxImageSize)
        return Problem{"size", "must be two integers in 1.." + std::to_string(L::kMaxImageSize) + ", got " +
                                   std::to_string(width) + "x" + std::to_string(height)};
    if (!(sample_distance > 0) || !std::isfinite(sample_distance))
        return Problem{"sample_distance", "must be a positive number" + got(sample_distance)};
    if (auto p = int_range("subspace_length", subspace_length, 1, L::kMaxSubspace)) return p;
    if (!(termination > 0 && termination <= 1))
        return Problem{"termination", "must be in (0, 1]" + got(termination)};
    if (auto p = int_range("threads", threads, 0, L::kMaxThreads)) return p;
    if (auto p = int_range("lut_size", lut_size, L::kMinTable, L::kMaxTable)) return p;
    if (!(tolerance > 0 && tolerance < 1)) return Problem{"tolerance", "must be in (0, 1)" + got(tolerance)};
    if (auto p = int_range("preintegration_size", preintegration_size, L::kMinPreintegration,
                           L::kMaxPreintegration))
        return p;
    return std::nullopt;
}

void RenderSettings::validate(const std::string& who) const {
    if (auto p = problem()) fail(who + ": render setting " + p->str());
}

void RenderSettingsInput::merge(const RenderSettingsInput& later) {
    auto take = [](auto& mine, const auto& theirs) {
        if (theirs) mine = theirs;
    };
    take(width, later.width);
    take(height, later.height);
    take(sample_distance, later.sample_distance);
    take(subspace_length, later.subspace_length);
    take(overlap, later.overlap);
    take(termination, later.termination);
    take(threads, later.threads);
    take(lut_size, later.lut_size);
    take(integrator, later.integrator);
    take(tolerance, later.tolerance);
    take(preintegration_size, later.preintegration_size);
    take(sample_array, later.sample_array);
}

RenderSettings RenderSettingsInput::over(RenderSettings st) const {
    auto put = [](auto& field, const auto& given) {
        if (given) field = *given;
    };
    put(st.width, width);
    put(st.height, height);
    put(st.sample_distance, sample_distance);
    put(st.subspace_length, subspace_length);
    put(st.overlap, overlap);
    put(st.termination, termination);
    put(st.threads, threads);
    put(st.lut_size, lut_size);
    put(st.integrator, integrator);
    put(st.tolerance, tolerance);
    put(st.preintegration_size, preintegration_size);
    put(st.sample_array, sample_array);
    return st;
}

RenderSettings RenderSettingsInput::resolve(double default_sample_distance) const {
    RenderSettings base;
    if (default_sample_distance > 0) base.sample_distance = default_sample_distance;
    RenderSettings st = over(base);
    st.validate("render settings");
    return st;
}

}  // namespace mvr
