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

namespace {

// Every setting once: the input's optional field and the settings' field it sets.
template <class F>
void for_each_field(F&& f) {
    using I = RenderSettingsInput;
    using S = RenderSettings;
    f(&I::width, &S::width);
    f(&I::height, &S::height);
    f(&I::sample_distance, &S::sample_distance);
    f(&I::subspace_length, &S::subspace_length);
    f(&I::overlap, &S::overlap);
    f(&I::termination, &S::termination);
    f(&I::threads, &S::threads);
    f(&I::lut_size, &S::lut_size);
    f(&I::integrator, &S::integrator);
    f(&I::tolerance, &S::tolerance);
    f(&I::preintegration_size, &S::preintegration_size);
    f(&I::sample_array, &S::sample_array);
}

}  // namespace

void RenderSettingsInput::merge(const RenderSettingsInput& later) {
    for_each_field([&](auto given, auto) {
        if (later.*given) this->*given = later.*given;
    });
}

RenderSettings RenderSettingsInput::over(RenderSettings st) const {
    for_each_field([&](auto given, auto field) {
        if (this->*given) st.*field = *(this->*given);
    });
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
