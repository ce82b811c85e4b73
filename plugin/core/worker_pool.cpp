// The worker pool of the CPU renders (worker_pool_internal.h).
#include <chrono>
#include <condition_variable>
#include <mutex>

#include <pthread.h>

#include "plugin/core/worker_pool_internal.h"

namespace mvr::detail {

int thread_count(int requested) {
    if (requested > 0) return requested;
    // Asked once: glibc reads /sys/devices/system/cpu/online on every call (an open, a read
    // and a close: microseconds of a frame that may take a hundred).
    static const unsigned h = std::thread::hardware_concurrency();
    return h ? static_cast<int>(h) : 1;
}

namespace {

// Worker threads kept between frames: starting and joining threads for every frame cost
// about 0.1 ms of system time, a quarter of a small frame. One frame at a time uses them (a
// render that finds them busy, from another thread, starts its own).
// A worker that finished waits a short while (kSpin) spinning before it sleeps, and the
// caller spins for its workers' last items the same way: on this virtual machine a wake-up
// through the kernel took tens of microseconds, a tenth of a small frame, each way. Frames
// that follow each other (a camera moving) so find the workers awake; a worker idle longer
// sleeps as before.
// A process forked from one with workers has none of them (fork copies one thread): the pool
// then starts no job. Marked by a fork handler, not by comparing getpid() at every frame: on
// this virtual machine a system call took 1.2 us, a hundredth of a small frame.
std::atomic<bool> g_forked{false};

class WorkerPool {
public:
    WorkerPool() { pthread_atfork(nullptr, nullptr, [] { g_forked.store(true); }); }  // (one pool)
    ~WorkerPool() {
        if (g_forked.load()) {  // a forked child: the workers are its parent's
            for (auto& t : threads_) t.detach();
            return;
        }
        {
            std::lock_guard<std::mutex> lock(m_);
            stop_ = true;
            generation_.fetch_add(1, std::memory_order_release);
        }
        wake_.notify_all();
        for (auto& t : threads_) t.join();
    }
    // Runs job(0) here and job(1) .. job(n - 1) on the workers; false (nothing run) when the
    // pool is in use.
    bool run(int n, const std::function<void(int)>& job) {
        std::unique_lock<std::mutex> busy(busy_, std::try_to_lock);
        if (!busy.owns_lock() || g_forked.load(std::memory_order_relaxed)) return false;
        {
            std::lock_guard<std::mutex> lock(m_);
            while (static_cast<int>(threads_.size()) < n - 1) {
                const int id = static_cast<int>(threads_.size()) + 1;
                threads_.emplace_back([this, id] { loop(id); });
            }
            job_ = &job;
            workers_ = n - 1;
            remaining_.store(n - 1, std::memory_order_relaxed);
            generation_.fetch_add(1, std::memory_order_release);
        }
        wake_.notify_all();
        job(0);
        if (!spin([&] { return remaining_.load(std::memory_order_acquire) == 0; })) {
            std::unique_lock<std::mutex> lock(m_);
            done_.wait(lock, [&] { return remaining_.load(std::memory_order_acquire) == 0; });
        }
        job_ = nullptr;
        return true;
    }

private:
    static constexpr std::chrono::microseconds kSpin{200};
    // Polls ready() for up to kSpin; true once it holds.
    template <typename Ready>
    static bool spin(Ready&& ready) {
        const auto until = std::chrono::steady_clock::now() + kSpin;
        for (int i = 0;; ++i) {
            if (ready()) return true;
#if defined(__x86_64__) || defined(__i386__)
            __builtin_ia32_pause();
#endif
            if ((i & 63) == 63 && std::chrono::steady_clock::now() > until) return false;
        }
    }
    void loop(int id) {
        uint64_t seen = 0;
        for (;;) {
            auto fresh = [&] { return generation_.load(std::memory_order_acquire) != seen; };
            if (!spin(fresh)) {
                std::unique_lock<std::mutex> lock(m_);
                wake_.wait(lock, fresh);
            }
            seen = generation_.load(std::memory_order_acquire);
            if (stop_) return;
            if (id > workers_) continue;
            (*job_)(id);
            if (remaining_.fetch_sub(1, std::memory_order_acq_rel) == 1) {
                std::lock_guard<std::mutex> lock(m_);
                done_.notify_one();
            }
        }
    }
    std::mutex busy_, m_;
    std::condition_variable wake_, done_;
    std::vector<std::thread> threads_;
    // Written by run() before generation_ moves on (release), read by the workers after
    // they see it move (acquire).
    const std::function<void(int)>* job_ = nullptr;
    int workers_ = 0;
    bool stop_ = false;
    std::atomic<int> remaining_{0};
    std::atomic<uint64_t> generation_{0};
};

WorkerPool& worker_pool() {
    static WorkerPool pool;
    return pool;
}

}  // namespace

bool run_on_workers(int n, const std::function<void(int)>& job) { return worker_pool().run(n, job); }

}  // namespace mvr::detail
