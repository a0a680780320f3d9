#include "tamr/tensor/blas_kernel.hpp"

#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <string>
#include <string_view>

#include "tamr/core/log.hpp"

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

void select_blas_kernel(char** argv) {
    if (std::getenv("OPENBLAS_CORETYPE") || std::getenv("TAMR_KEEP_BLAS_KERNEL")) return;
    const char* best = best_blas_kernel();
    if (!best) return;
    // Only the generic fallbacks are replaced; a kernel OpenBLAS recognized is kept.
    const std::string_view current = blas_kernel_name();
    const bool fallback = current == "Prescott" || current == "Core2" || current == "Penryn" ||
                          current == "Dunnington" || current == "Nehalem" || current == "Atom" ||
                          (current == "Sandybridge" && std::strcmp(best, "Sandybridge") != 0);
    if (!fallback) return;
    setenv("OPENBLAS_CORETYPE", best, 1);
    execv("/proc/self/exe", argv);
    log_info(std::string("OpenBLAS uses its generic '") + std::string(current) +
             "' kernels on this CPU and re-executing with OPENBLAS_CORETYPE=" + best +
             " failed; set it yourself for up to 8x faster products");
}

}  // namespace tamr
