#include "tamr/tensor/blas_kernel.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <string_view>

#include "tamr/core/log.hpp"
#include "tamr/tensor/blas.hpp"

extern "C" char* openblas_get_corename(void);

namespace tamr {

const char* blas_kernel_name() { return openblas_get_corename(); }

const char* best_blas_kernel() {
#if defined(__x86_64__)
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bw"))
        return "SkylakeX";
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return "Haswell";
#endif
    return nullptr;
}

std::size_t address_space_limit() {
    rlimit limit{};
    if (getrlimit(RLIMIT_AS, &limit) != 0 || limit.rlim_cur == RLIM_INFINITY) return 0;
    return static_cast<std::size_t>(limit.rlim_cur);
}

std::size_t address_space_left() {
    const std::size_t limit = address_space_limit();
    if (!limit) return SIZE_MAX;
    // /proc/self/statm: the first field is the mapped size in pages. Unreadable: assume no room.
    unsigned long long pages = 0;
    std::FILE* statm = std::fopen("/proc/self/statm", "r");
    if (!statm) return 0;
    const bool read = std::fscanf(statm, "%llu", &pages) == 1;
    std::fclose(statm);
    if (!read) return 0;
    const std::size_t mapped = static_cast<std::size_t>(pages) * static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
    return mapped >= limit ? 0 : limit - mapped;
}

std::size_t threads_within_address_space() {
    const std::size_t left = address_space_left();
    return left == SIZE_MAX ? SIZE_MAX : left / kThreadAddressSpace;
}

int blas_threads_beside(std::size_t threads) {
    const std::size_t left = address_space_left();
    if (left == SIZE_MAX) return static_cast<int>(threads);
    const std::size_t pool = threads * kThreadAddressSpace;
    const std::size_t extra = left > pool ? (left - pool) / kBlasBufferBytes : 0;  // OpenBLAS's workers beyond the caller
    return static_cast<int>(std::min<std::size_t>(1 + extra, std::max<std::size_t>(threads, 1)));
}

namespace {

// The kernel to set OPENBLAS_CORETYPE to, or nullptr to keep the one OpenBLAS chose.
const char* kernel_to_select() {
    if (std::getenv("OPENBLAS_CORETYPE") || std::getenv("TAMR_KEEP_BLAS_KERNEL")) return nullptr;
    const char* best = best_blas_kernel();
    if (!best) return nullptr;
    // Only the generic fallbacks are replaced; a kernel OpenBLAS recognized is kept.
    const std::string_view current = blas_kernel_name();
    const bool fallback = current == "Prescott" || current == "Core2" || current == "Penryn" ||
                          current == "Dunnington" || current == "Nehalem" || current == "Atom" ||
                          (current == "Sandybridge" && std::strcmp(best, "Sandybridge") != 0);
    return fallback ? best : nullptr;
}

// True where OpenBLAS's own threads should not be started: the user chose no thread count for it,
// and the address-space limit leaves no room for their buffers beside a pool thread per thread of
// OpenBLAS's. They map their buffers as they start, perhaps after this check: counted as unmapped.
bool keep_blas_single_threaded() {
    if (std::getenv("OPENBLAS_NUM_THREADS") || std::getenv("GOTO_NUM_THREADS") || std::getenv("OMP_NUM_THREADS")) return false;
    const std::size_t threads = static_cast<std::size_t>(std::max(blas_threads(), 1)), left = address_space_left();
    return threads > 1 && left != SIZE_MAX && left < (threads - 1) * kBlasBufferBytes + threads * kThreadAddressSpace;
}

}  // namespace

void prepare_blas(char** argv) {
    const char* kernel = kernel_to_select();
    const bool single = keep_blas_single_threaded();
    if (!kernel && !single) return;
    if (kernel) setenv("OPENBLAS_CORETYPE", kernel, 1);
    if (single) setenv("OPENBLAS_NUM_THREADS", "1", 1);
    execv("/proc/self/exe", argv);
    if (kernel)
        log_info(std::string("OpenBLAS uses its generic '") + blas_kernel_name() + "' kernels on this CPU and re-executing with OPENBLAS_CORETYPE=" +
                 kernel + " failed; set it yourself for up to 8x faster products");
    if (single)
        std::fprintf(stderr, "tamr: warning: under this address-space limit, re-executing with OPENBLAS_NUM_THREADS=1 failed: "
                             "OpenBLAS's threads map %zu MiB each and wait forever for room; set it yourself\n", kBlasBufferBytes >> 20);
}

}  // namespace tamr
