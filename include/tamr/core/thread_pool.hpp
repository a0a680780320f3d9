#pragma once
// A fixed pool of worker threads for independent tasks (bricks, tensor slices).
// DESIGN.md: tasks on the pool call single-threaded BLAS; big single operations use
// multithreaded BLAS; never both at once.

#include <condition_variable>
#include <cstddef>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace tamr {

class ThreadPool {
public:
    /// The most workers a pool takes: far above any core count, far below what exhausts a process.
    static constexpr std::size_t kMaxThreads = 1024;
    /// `threads` workers; 0 means std::thread::hardware_concurrency(). Throws InvalidArgument above
    /// kMaxThreads and Error when the system cannot start them (the started ones are joined).
    explicit ThreadPool(std::size_t threads = 0);
    ~ThreadPool();
    ThreadPool(const ThreadPool&) = delete;
    ThreadPool& operator=(const ThreadPool&) = delete;

    /// Threads that run a parallel_for: the workers plus the calling thread.
    std::size_t size() const { return workers_.size() + 1; }

    /// True on a thread that is running a parallel_for body (of any pool). Code that could
    /// fan out itself (a batched TTM) runs sequentially there instead.
    static bool in_parallel_region();

    /// Calls body(i) for every i in [0, count), spread over the workers and the calling
    /// thread, and returns when all are done. The first exception thrown by a body is
    /// rethrown here (the remaining indices are still consumed but skipped).
    /// A body that calls parallel_for runs that loop sequentially. Thread safe: while one
    /// caller's loop runs on the pool, a loop submitted by another thread runs sequentially on
    /// that thread (the pool runs one loop at a time).
    void parallel_for(std::size_t count, const std::function<void(std::size_t)>& body);

private:
    void worker_loop();
    void run_indices();

    std::vector<std::thread> workers_;
    std::mutex mutex_;
    std::mutex submit_;  // held by the one caller whose loop the workers run
    std::condition_variable wake_;
    std::condition_variable done_;
    const std::function<void(std::size_t)>* body_ = nullptr;
    std::size_t count_ = 0;
    std::size_t next_ = 0;
    std::size_t active_ = 0;
    std::size_t generation_ = 0;
    std::exception_ptr error_;
    bool stop_ = false;
};

/// The process-wide pool, sized to the hardware on first use.
ThreadPool& default_thread_pool();

/// Replaces the process-wide pool by one of `threads` (0: the hardware). Call it at start-up
/// (a CLI's --threads), never while the pool is in use.
void set_default_thread_count(std::size_t threads);

}  // namespace tamr
