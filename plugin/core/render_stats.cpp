#include "plugin/core/render_stats.h"

#include <algorithm>
#include <cstdio>

namespace mvr {

std::string RenderStats::str() const {
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "%.1f ms (%s), %llu rays, %llu samples (%.1f per ray, %.3fx those inside the volumes up to termination), "
                  "%llu subspaces (%llu with one volume), %llu skipped, %llu rays terminated early",
                  seconds * 1e3, simd.c_str(), static_cast<unsigned long long>(rays),
                  static_cast<unsigned long long>(samples),
                  rays ? static_cast<double>(samples) / rays : 0.0,
                  samples_needed ? static_cast<double>(samples) / samples_needed : 1.0,
                  static_cast<unsigned long long>(subspaces),
                  static_cast<unsigned long long>(single_volume_subspaces),
                  static_cast<unsigned long long>(subspaces_skipped),
                  static_cast<unsigned long long>(terminated));
    std::string out = buf;
    if (packet_rays) {
        std::snprintf(buf, sizeof buf, "; %llu rays in packets (%llu of them queued, lanes refilled %llu times; %.0f%% of the lanes used)",
                      static_cast<unsigned long long>(packet_rays), static_cast<unsigned long long>(queue_rays),
                      static_cast<unsigned long long>(queue_refills),
                      packet_lane_slots ? 100.0 * static_cast<double>(packet_samples) / packet_lane_slots : 0.0);
        out += buf;
    }
    return out;
}

std::string RenderStats::paths() const {
    const uint64_t per_ray = rays - std::min(rays, packet_rays);
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "%llu rays: %llu in packets (%llu of them queued; %llu lane steps combined samples of several "
                  "volumes), %llu ray by ray (%llu subspaces with one volume composited directly, %llu through the "
                  "sample array, %llu skipped); %llu empty samples jumped",
                  static_cast<unsigned long long>(rays), static_cast<unsigned long long>(packet_rays),
                  static_cast<unsigned long long>(queue_rays), static_cast<unsigned long long>(packet_overlap_steps),
                  static_cast<unsigned long long>(per_ray), static_cast<unsigned long long>(single_volume_subspaces),
                  static_cast<unsigned long long>(subspaces - std::min(subspaces, single_volume_subspaces)),
                  static_cast<unsigned long long>(subspaces_skipped), static_cast<unsigned long long>(samples_jumped));
    return buf;
}

RenderStats& RenderStats::operator+=(const RenderStats& o) {
    pixels_traced += o.pixels_traced;
    rays += o.rays;
    samples += o.samples;
    samples_needed += o.samples_needed;
    samples_inside += o.samples_inside;
    subspaces += o.subspaces;
    single_volume_subspaces += o.single_volume_subspaces;
    subspaces_skipped += o.subspaces_skipped;
    samples_jumped += o.samples_jumped;
    terminated += o.terminated;
    packet_rays += o.packet_rays;
    packet_samples += o.packet_samples;
    packet_lane_slots += o.packet_lane_slots;
    packet_overlap_steps += o.packet_overlap_steps;
    queue_rays += o.queue_rays;
    queue_refills += o.queue_refills;
    return *this;
}

}  // namespace mvr
