#include "tamr/core/thread_pool.hpp"

#include <algorithm>
#include <exception>
#include <memory>
#include <string>
#include <system_error>

#include "tamr/core/error.hpp"

namespace tamr {

namespace {
thread_local int t_parallel_depth = 0;

struct ParallelRegion {
    ParallelRegion() { ++t_parallel_depth; }
    ~ParallelRegion() { --t_parallel_depth; }
};
}  // namespace

bool ThreadPool::in_parallel_region() { return t_parallel_depth > 0; }

ThreadPool::ThreadPool(std::size_t threads) {
    if (threads == 0) threads = std::max<std::size_t>(1, std::thread::hardware_concurrency());
    if (threads > kMaxThreads)
        throw InvalidArgument("thread pool: " + std::to_string(threads) + " threads, at most " + std::to_string(kMaxThreads));
    // The calling thread takes part in parallel_for, so it counts as one of the workers.
    try {
        for (std::size_t i = 1; i < threads; ++i) workers_.emplace_back([this] { worker_loop(); });
    } catch (const std::system_error& e) {
        // The destructor does not run for a constructor that throws: stop what was started.
        {
            std::lock_guard lock(mutex_);
            stop_ = true;
        }
        wake_.notify_all();
        for (auto& w : workers_) w.join();
        throw Error("thread pool: cannot start " + std::to_string(threads) + " threads (" + e.what() + ")");
    }
}

ThreadPool::~ThreadPool() {
    {
        std::lock_guard lock(mutex_);
        stop_ = true;
    }
    wake_.notify_all();
    for (auto& w : workers_) w.join();
}

void ThreadPool::run_indices() {
    for (;;) {
        std::size_t i;
        {
            std::lock_guard lock(mutex_);
            if (next_ >= count_) return;
            i = next_++;
            if (error_) continue;
        }
        try {
            ParallelRegion region;
            (*body_)(i);
        } catch (...) {
            std::lock_guard lock(mutex_);
            if (!error_) error_ = std::current_exception();
        }
    }
}

void ThreadPool::worker_loop() {
    std::size_t seen = 0;
    for (;;) {
        {
            std::unique_lock lock(mutex_);
            wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
            if (stop_) return;
            seen = generation_;
            ++active_;
        }
        run_indices();
        {
            std::lock_guard lock(mutex_);
            --active_;
        }
        done_.notify_all();
    }
}

void ThreadPool::parallel_for(std::size_t count, const std::function<void(std::size_t)>& body) {
    if (count == 0) return;
    std::unique_lock submit(submit_, std::defer_lock);
    if (workers_.empty() || count == 1 || in_parallel_region() || !submit.try_lock()) {
        // Nested, trivial, or the pool is busy with another thread's loop: run it here.
        ParallelRegion region;
        for (std::size_t i = 0; i < count; ++i) body(i);
        return;
    }
    {
        std::lock_guard lock(mutex_);
        body_ = &body;
        count_ = count;
        next_ = 0;
        error_ = nullptr;
        ++generation_;
    }
    wake_.notify_all();
    run_indices();
    std::exception_ptr error;
    {
        std::unique_lock lock(mutex_);
        done_.wait(lock, [&] { return next_ >= count_ && active_ == 0; });
        body_ = nullptr;
        error = error_;
        error_ = nullptr;
    }
    if (error) std::rethrow_exception(error);
}

namespace {
std::unique_ptr<ThreadPool>& default_pool_slot() {
    static std::unique_ptr<ThreadPool> pool;
    return pool;
}
std::mutex& default_pool_mutex() {
    static std::mutex m;
    return m;
}
}  // namespace

ThreadPool& default_thread_pool() {
    std::lock_guard lock(default_pool_mutex());  // the first use may come from several threads
    auto& pool = default_pool_slot();
    if (!pool) pool = std::make_unique<ThreadPool>();
    return *pool;
}

void set_default_thread_count(std::size_t threads) {
    std::lock_guard lock(default_pool_mutex());
    default_pool_slot() = std::make_unique<ThreadPool>(threads);
}

}  // namespace tamr
