// Internal to plugin/core's CPU backend (not a public header: no client outside plugin/core
// includes it).
// The one owner of the CPU backend's process-wide state: the switches of kernel.h
// (set_simd_enabled, set_skipping_enabled) and the caches of tables and bricks. Each cache is
// bounded (cleared when full: scenes rarely change) and safe to use from any thread.
#pragma once

#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>

#include "plugin/core/tables_internal.h"

namespace mvr::detail {

// A map of entries built on demand, shared by all threads, cleared when it holds more than
// `bound` entries (a bound, not an LRU).
template <typename Key, typename Entry>
class BoundedCache {
public:
    explicit BoundedCache(size_t bound) : bound_(bound) {}
    // The entry under key if valid(entry), else build()'s, stored under key. Built outside the
    // lock: two threads may both build one; either result is the same.
    template <typename Valid, typename Build>
    Entry get(const Key& key, Valid&& valid, Build&& build) {
        {
            std::lock_guard<std::mutex> lock(mu_);
            auto it = map_.find(key);
            if (it != map_.end() && valid(it->second)) return it->second;
        }
        Entry e = build();
        std::lock_guard<std::mutex> lock(mu_);
        if (map_.size() > bound_) map_.clear();
        map_[key] = e;
        return e;
    }
    template <typename Build>
    Entry get(const Key& key, Build&& build) {
        return get(key, [](const Entry&) { return true; }, std::forward<Build>(build));
    }

private:
    std::mutex mu_;
    std::map<Key, Entry> map_;
    const size_t bound_;
};

struct Runtime {
    std::atomic<bool> simd{true};      // kernel::set_simd_enabled: the vector path
    std::atomic<bool> skipping{true};  // kernel::set_skipping_enabled: empty-space bricks
    BoundedCache<std::string, std::shared_ptr<const kernel::Lut>> luts{1024};
    BoundedCache<std::string, std::shared_ptr<const PreintegrationTable>> preintegration{64};
    BoundedCache<BrickKey, BrickEntry> bricks{512};
    BoundedCache<std::pair<const BrickData*, std::string>, VisEntry> visibility{256};
};

// The process's one Runtime.
Runtime& runtime();

}  // namespace mvr::detail
