#!/usr/bin/env bash
# Tiled builds (model 1, then model 2) stay within their budget in address space too (issue 18), and
# tamr neither hangs nor starts what cannot fit under such a limit (the last part). A 4096^2 plane
# under `ulimit -v` 800 MB, --memory 64MiB. The untiled build of that plane reserves its windows up
# front and peaks at 1851 MB of address space (under this limit it stops at once with "out of
# memory"; a 16384^2 plane would want ~64 GB), which the tiled build must not do.
# The tiled build's own peak is 603 MB (VmPeak, 2026-12-25, 2-core Xeon, the command below without
# the ulimit): most of it is fixed cost, not data — OpenBLAS maps a 128 MB buffer for every thread
# that calls BLAS (the main thread, the pool's worker and OpenBLAS's own worker: 384 MB), glibc
# reserves a 64 MB arena for the worker, and the libraries' text is ~70 MB. The limit was 600 MB,
# 0.5% under that peak, and CI's machine tipped over it (the index's zstd context at finish); 800 MB
# leaves 25% over the peak and still fails the untiled build by 2.3x.
#   measure: tamr compress synthetic:procedural:4096,4096,8 -o w.tamr --memory 64MiB -q --threads 2 &
#   and read VmPeak from /proc/$!/status just before it ends (its resident peak is far lower)
# Run by ctest as memory.TiledBuildWithinAnAddressSpaceLimit (not under the sanitizers, whose
# shadow memory needs more address space than the limit).
#   tests/apps/memory_bound_test.sh TAMR
set -euo pipefail
tamr=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# Thread stacks and malloc arenas count against the limit: OpenBLAS would start one thread per
# core before --threads applies, glibc an arena per thread.
export OPENBLAS_NUM_THREADS=2 MALLOC_ARENA_MAX=2
( ulimit -v 800000 && exec "$tamr" compress synthetic:procedural:4096,4096,8 -o "$work/wide.tamr" --memory 64MiB -q --threads 2 >/dev/null ) ||
  { echo "FAIL: the tiled build of a 4096^2 plane did not run within 800 MB of address space" >&2; exit 1; }
"$tamr" info "$work/wide.tamr" | grep -q "4096 x 4096 x 8" || { echo "FAIL: the container does not open" >&2; exit 1; }
echo "a tiled 4096^2 build ran within 800 MB of address space"
# The limit must still separate the two: the untiled build of the same plane (no --memory) has to
# run out of it (at once: its windows are reserved before any work), or this test shows nothing.
if ( ulimit -v 800000 && exec timeout 120 "$tamr" compress synthetic:procedural:4096,4096,8 -o "$work/untiled.tamr" -q --threads 2 ) 2>"$work/untiled.txt"; then
  echo "FAIL: the untiled build also ran within 800 MB: the limit no longer tests the tiling" >&2; exit 1
fi
grep -q "out of memory" "$work/untiled.txt" || { cat "$work/untiled.txt" >&2; echo "FAIL: the untiled build failed, but not for memory" >&2; exit 1; }
# Model 2 likewise, within 1000 MB: its untiled build of this plane peaks at 733 MB resident (and
# under this limit never completes: OpenBLAS retries its buffers), its tiled build at 622 MB of
# address space (VmPeak, measured as above with --model global --memory 128MiB).
( ulimit -v 1000000 && exec "$tamr" compress synthetic:procedural:4096,4096,8 -o "$work/wide2.tamr" --model global --memory 128MiB --threads 2 >"$work/wide2.txt" 2>&1 ) ||
  { cat "$work/wide2.txt" >&2; echo "FAIL: the tiled model-2 build of a 4096^2 plane did not run within 1000 MB of address space" >&2; exit 1; }
grep -q "tiles of" "$work/wide2.txt" || { echo "FAIL: the model-2 build with --memory 128MiB was not tiled" >&2; exit 1; }
"$tamr" info "$work/wide2.tamr" | grep -q "4096 x 4096 x 8" || { echo "FAIL: the model-2 container does not open" >&2; exit 1; }
echo "a tiled model-2 4096^2 build ran within 1000 MB of address space"
# OpenBLAS maps 128 MB for each of its own threads (one per core, started when it loads) and for
# every thread that calls it, and retries a mapping that does not fit forever: `tamr --version`
# under 150 MB on 2 cores never ended. Under a tight limit tamr now runs OpenBLAS single-threaded
# when the user set no thread count for it (src/tensor/blas_kernel.cpp, prepare_blas; on one core
# there is no such thread and the first check cannot fail), refuses a --threads whose threads do
# not fit (about 200 MB each) and, without --threads, compresses on as many cores as fit.
no_blas_env="env -u OPENBLAS_NUM_THREADS -u GOTO_NUM_THREADS -u OMP_NUM_THREADS"
( ulimit -v 150000 && exec $no_blas_env timeout 60 "$tamr" --version >/dev/null ) ||
  { echo "FAIL: tamr --version did not end under 150 MB of address space (rc $?)" >&2; exit 1; }
small=synthetic:procedural:64,64,64
if ( ulimit -v 600000 && exec $no_blas_env timeout 60 "$tamr" compress $small -o "$work/t8.tamr" --threads 8 ) 2>"$work/t8.txt"; then
  echo "FAIL: --threads 8 (8 x 128 MB of OpenBLAS buffers) was not refused under 600 MB" >&2; exit 1
fi
fit=$(sed -n 's/.*leaves room for \([0-9][0-9]*\): use --threads \1 or raise the limit.*/\1/p' "$work/t8.txt")
[ -n "$fit" ] || { cat "$work/t8.txt" >&2; echo "FAIL: --threads 8 under 600 MB did not say which thread count fits" >&2; exit 1; }
( ulimit -v 600000 && exec $no_blas_env timeout 120 "$tamr" compress $small -o "$work/fit.tamr" --threads "$fit" -q >/dev/null ) ||
  { echo "FAIL: --threads $fit, the count the refusal named, did not run under 600 MB" >&2; exit 1; }
if [ "$(nproc)" -ge 2 ]; then  # 400 MB holds one thread of ~200 MB beside the program's ~80, not two
  ( ulimit -v 400000 && exec $no_blas_env timeout 120 "$tamr" compress $small -o "$work/auto.tamr" ) >"$work/auto.txt" 2>&1 ||
    { cat "$work/auto.txt" >&2; echo "FAIL: compress without --threads did not run under 400 MB" >&2; exit 1; }
  grep -q "threads fit the address-space limit .*: compressing on 1" "$work/auto.txt" ||
    { cat "$work/auto.txt" >&2; echo "FAIL: compress without --threads under 400 MB did not say it runs on 1 thread" >&2; exit 1; }
fi
echo "under an address-space limit tamr ends, refuses a thread count that does not fit and fits its default"
