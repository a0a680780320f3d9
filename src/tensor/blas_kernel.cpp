#include "tamr/tensor/blas_kernel.hpp"

#include <sys/resource.h>
#include <unistd.h>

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

std::size_t blas_buffers_left() {
    const std::size_t limit = address_space_limit();
    if (!limit) return SIZE_MAX;
    // /proc/self/statm: the first field is the mapped size in pages.
    unsigned long long pages = 0;
    if (std::FILE* statm = std::fopen("/proc/self/statm", "r")) {
        if (std::fscanf(statm, "%llu", &pages) != 1) pages = 0;
        std::fclose(statm);
    }
    const std::size_t mapped = static_cast<std::size_t>(pages) * static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
    return mapped >= limit ? 0 : (limit - mapped) / kBlasBufferBytes;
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

// True where OpenBLAS's own threads should not be started: under an address-space limit, when the
// user chose no thread count for it.
bool keep_blas_single_threaded() {
    if (!address_space_limit() || blas_threads() <= 1) return false;
    return !std::getenv("OPENBLAS_NUM_THREADS") && !std::getenv("GOTO_NUM_THREADS") && !std::getenv("OMP_NUM_THREADS");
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
        log_info("under an address-space limit, re-executing with OPENBLAS_NUM_THREADS=1 failed: OpenBLAS's threads map " +
                 std::to_string(kBlasBufferBytes >> 20) + " MiB each; set it yourself if tamr hangs");
}

}  // namespace tamr
