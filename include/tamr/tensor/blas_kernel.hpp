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

/// What one thread of tamr's pool may map beside the data: its OpenBLAS buffer, its stack (8 MiB)
/// and a glibc arena (64 MiB). A heuristic, not a bound (docs/decisions.md).
inline constexpr std::size_t kThreadAddressSpace = kBlasBufferBytes + (std::size_t{72} << 20);

/// The OpenBLAS kernel in use ("SkylakeX", "Haswell", "Prescott", ...).
const char* blas_kernel_name();

/// The kernel this CPU's instruction set supports best (nullptr if not x86-64 AVX2/AVX-512).
const char* best_blas_kernel();

/// The process's address-space limit (RLIMIT_AS, `ulimit -v`) in bytes; 0 when there is none.
std::size_t address_space_limit();

/// Bytes the address-space limit leaves beside what the process maps now (its VmSize); SIZE_MAX
/// without a limit.
std::size_t address_space_left();

/// How many threads of kThreadAddressSpace fit in address_space_left(); SIZE_MAX without a limit.
std::size_t threads_within_address_space();

/// OpenBLAS's thread count for `threads` pool threads: `threads`, or under an address-space limit
/// as many as their buffers fit beside the pool's (at least 1).
int blas_threads_beside(std::size_t threads);

/// Call first thing in main(), before MPI starts: re-executes the program (the variables are read
/// only when OpenBLAS loads) with
/// - OPENBLAS_CORETYPE set, if OpenBLAS fell back to an older kernel than the CPU supports and it
///   is not set (TAMR_KEEP_BLAS_KERNEL=1 keeps the detected kernel);
/// - OPENBLAS_NUM_THREADS=1, where none of OPENBLAS_NUM_THREADS, GOTO_NUM_THREADS and
///   OMP_NUM_THREADS is set, OpenBLAS started threads of its own and the address-space limit
///   leaves no room for their buffers beside a pool thread (kThreadAddressSpace) per thread. The
///   builders call BLAS single-threaded from their own threads; the products outside them (CP-ALS,
///   whole-volume reconstruction) then run on one core.
/// Returns normally when nothing needs to change or the re-exec fails (then a warning is printed).
void prepare_blas(char** argv);

}  // namespace tamr
