#pragma once
// The OpenBLAS process setup the programs do first thing in main():
// - Kernels. OpenBLAS picks its kernels from the CPU model at load time; a CPU newer than the
//   library (this machine: Xeon model 207, unknown to OpenBLAS 0.3.21) falls back to the generic
//   "Prescott" kernels, 8x slower for sgemm here. See docs/decisions.md, "BLAS kernel".
// - Address space. OpenBLAS maps a buffer for every thread that calls it and for each of its own
//   threads, which it starts at load time, one per core. Under an address-space limit (`ulimit -v`,
//   a scheduler's h_vmem) where that buffer does not fit, the thread retries the mapping forever:
//   `tamr --version` under `ulimit -v 150000` on 2 cores never ended. See docs/decisions.md,
//   "OpenBLAS under an address-space limit".

#include <cstddef>

namespace tamr {

/// The address space OpenBLAS maps for each thread that calls it (its BUFFER_SIZE: 128 MiB in
/// Debian 12's 0.3.21 on x86-64, measured with `strace -e trace=mmap`), resident only as used.
inline constexpr std::size_t kBlasBufferBytes = std::size_t{128} << 20;

/// The OpenBLAS kernel in use ("SkylakeX", "Haswell", "Prescott", ...).
const char* blas_kernel_name();

/// The kernel this CPU's instruction set supports best (nullptr if not x86-64 AVX2/AVX-512).
const char* best_blas_kernel();

/// The process's address-space limit (RLIMIT_AS, `ulimit -v`) in bytes; 0 when there is none.
std::size_t address_space_limit();

/// How many more OpenBLAS buffers of kBlasBufferBytes fit under the address-space limit beside
/// what the process maps now (its VmSize); SIZE_MAX without a limit.
std::size_t blas_buffers_left();

/// Call first thing in main(), before MPI starts: re-executes the program (the variables are read
/// only when OpenBLAS loads) with
/// - OPENBLAS_CORETYPE set, if OpenBLAS fell back to an older kernel than the CPU supports and it
///   is not set (TAMR_KEEP_BLAS_KERNEL=1 keeps the detected kernel);
/// - OPENBLAS_NUM_THREADS=1, under an address-space limit where none of OPENBLAS_NUM_THREADS,
///   GOTO_NUM_THREADS and OMP_NUM_THREADS is set and OpenBLAS started threads of its own. tamr
///   parallelizes over bricks and rows with single-threaded BLAS calls, so they cost it nothing.
/// Returns normally when nothing needs to change or the re-exec fails (then a warning is printed).
void prepare_blas(char** argv);

}  // namespace tamr
