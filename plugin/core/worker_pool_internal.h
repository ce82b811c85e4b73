// Internal to plugin/core's CPU backend (not a public header: no client outside plugin/core
// includes it).
// The threads of a render: the worker pool kept between frames, and the share-out of a frame's
// items (rows or tiles) among threads.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <functional>
#include <thread>
#include <vector>

#include "plugin/core/raycaster.h"

namespace mvr::detail {

// The threads of a render: `requested`, or (0) the machine's hardware threads.
int thread_count(int requested);

// Runs job(0) on the calling thread and job(1) .. job(n - 1) on the pool's workers (worker_pool.cpp);
// false (nothing run) when the pool is in use by another render or the process is a fork's child.
bool run_on_workers(int n, const std::function<void(int)>& job);

// A share of the items 0 .. count-1: [front, back), both in one word so that its owner taking
// from the front and another thread taking from the back never take the same item.
struct alignas(64) ItemRange {
    std::atomic<uint64_t> fb{0};
    static uint64_t pack(uint32_t f, uint32_t b) { return uint64_t{b} << 32 | f; }
    // The front item (front true) or the back one; -1 when the range is empty.
    int take(bool front) {
        uint64_t v = fb.load(std::memory_order_relaxed);
        for (;;) {
            const uint32_t f = static_cast<uint32_t>(v), b = static_cast<uint32_t>(v >> 32);
            if (f >= b) return -1;
            const uint64_t w = front ? pack(f + 1, b) : pack(f, b - 1);
            if (fb.compare_exchange_weak(v, w, std::memory_order_relaxed)) return static_cast<int>(front ? f : b - 1);
        }
    }
    int left() const {
        const uint64_t v = fb.load(std::memory_order_relaxed);
        const uint32_t f = static_cast<uint32_t>(v), b = static_cast<uint32_t>(v >> 32);
        return f < b ? static_cast<int>(b - f) : 0;
    }
};

template <typename RowFn>
// Runs fn(thread, item) for items 0 .. count-1 (rows or tiles) on `threads` threads. Thread i
// owns the i-th of `threads` equal runs of items and takes them in order; once its run is
// done it takes the last items of the run with the most left. So a thread draws about the
// same part of the picture frame after frame, and finds that part's voxels in its own core's
// cache (a shared counter handed the items out by arrival, and at three cubes 8 apart the
// frames right after other work took up to 10 frames to reach their steady time).
void parallel_rows(int height, int threads, RowFn&& fn, const RenderProgress& progress,
                   const std::function<void(int)>& start = {}) {
    std::atomic<int> done{0};
    threads = std::max(1, threads);
    std::vector<ItemRange> ranges(static_cast<size_t>(threads));
    for (int i = 0; i < threads; ++i)
        ranges[static_cast<size_t>(i)].fb.store(
            ItemRange::pack(static_cast<uint32_t>(int64_t{height} * i / threads),
                            static_cast<uint32_t>(int64_t{height} * (i + 1) / threads)),
            std::memory_order_relaxed);
    auto worker = [&](int id) {
        if (start) start(id);
        for (;;) {
            int y = ranges[static_cast<size_t>(id)].take(true);
            while (y < 0) {
                // Own run done: the back of the fullest other one (none left: finished).
                int best = -1, most = 0;
                for (int r = 0; r < threads; ++r) {
                    const int n = ranges[static_cast<size_t>(r)].left();
                    if (n > most) most = n, best = r;
                }
                if (best < 0) break;
                y = ranges[static_cast<size_t>(best)].take(false);  // (not its own: that is empty)
            }
            if (y < 0) break;
            fn(id, y);
            if (!progress) continue;  // (a shared counter only for the progress)
            int d = done.fetch_add(1) + 1;
            if (id == 0) progress(static_cast<double>(d) / height);
        }
    };
    const std::function<void(int)> job = worker;
    if (threads <= 1) {
        worker(0);
    } else if (!run_on_workers(threads, job)) {
        std::vector<std::thread> pool;
        for (int i = 1; i < threads; ++i) pool.emplace_back(worker, i);
        worker(0);
        for (auto& t : pool) t.join();
    }
    if (progress) progress(1.0);
}

}  // namespace mvr::detail
