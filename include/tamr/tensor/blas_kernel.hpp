#pragma once
// OpenBLAS picks its kernels from the CPU model at load time; a CPU newer than the library
// (this machine: Xeon model 207, unknown to OpenBLAS 0.3.21) falls back to the generic
// "Prescott" kernels, 8x slower for sgemm here. See docs/decisions.md, "BLAS kernel".

namespace tamr {

/// The OpenBLAS kernel in use ("SkylakeX", "Haswell", "Prescott", ...).
const char* blas_kernel_name();

/// The kernel this CPU's instruction set supports best (nullptr if not x86-64 AVX2/AVX-512).
const char* best_blas_kernel();

/// Call first thing in main(): if OpenBLAS fell back to an older kernel than the CPU supports
/// and OPENBLAS_CORETYPE is not set, sets it and re-executes the program (the variable is only
/// read when the library loads). Returns normally when nothing needs to change or the re-exec
/// fails (then the slow kernel is used and a warning printed). Set TAMR_KEEP_BLAS_KERNEL=1 to
/// keep the detected kernel.
void select_blas_kernel(char** argv);

}  // namespace tamr
