# The README's two commands. Both install what is missing (scripts/setup.sh, Debian packages),
# then build Release into build/release.
#   make demo   builds and runs the main job on the embedded default dataset
#   make test   builds and runs the whole test suite, plus the unit tests under ASan + UBSan
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=

.PHONY: all demo test setup build build-sanitize test-sanitize test-tsan test-fuzz test-minimal bench clean

all: build

setup:
	@bash scripts/setup.sh

build: setup
	@cmake -S . -B build/release -G Ninja -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS) >/dev/null
	@cmake --build build/release -j $(JOBS)

demo: build
	./build/release/src/apps/tamr demo --images build/demo

# TAMR_REQUIRE_GL=1: the GL and viewer tests fail where EGL or Xvfb is missing instead of skipping
# (a developer without GL runs ctest directly and they skip).
test: build test-sanitize test-tsan test-fuzz test-minimal
	TAMR_REQUIRE_GL=1 ctest --test-dir build/release --output-on-failure -j $(JOBS)

build-sanitize: setup
	@cmake -S . -B build/sanitize -G Ninja -DCMAKE_BUILD_TYPE=Debug -DTAMR_SANITIZE=address,undefined -DTAMR_WITH_PYTHON=OFF \
	  -DTAMR_BUILD_BENCH=OFF $(CMAKE_FLAGS) >/dev/null
	@cmake --build build/sanitize -j $(JOBS)

# Every ASan (leaks included) and UBSan finding is fatal.
test-sanitize: build-sanitize
	ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	  ctest --test-dir build/sanitize --output-on-failure -j $(JOBS) -L unit

# The code that threads share (thread pool, the local group's collectives, decoded-brick cache, concurrent extraction through
# one cache, both models; the renderer's loader thread, on llvmpipe) under ThreadSanitizer.
# OpenBLAS is not instrumented: its own threads stay off (every decode calls it single-threaded
# anyway).
TSAN_TESTS = ThreadPool.*:LocalGroup.*:DecodedBrickCache.*:Models/DecodeBatch.ManyThreads*
TSAN_RENDER_TESTS = SlotCache.*:VolumeRenderer.*
test-tsan: setup
	@cmake -S . -B build/tsan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DTAMR_SANITIZE=thread -DTAMR_WITH_PYTHON=OFF \
	  -DTAMR_BUILD_BENCH=OFF -DTAMR_BUILD_APPS=OFF $(CMAKE_FLAGS) >/dev/null
	@cmake --build build/tsan -j $(JOBS) --target tamr_core_tests tamr_decode_tests tamr_render_tests
	OPENBLAS_NUM_THREADS=1 TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1 \
	  ./build/tsan/tests/tamr_core_tests --gtest_filter='$(TSAN_TESTS)'
	OPENBLAS_NUM_THREADS=1 TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1 \
	  ./build/tsan/tests/tamr_decode_tests --gtest_filter='$(TSAN_TESTS)'
	OPENBLAS_NUM_THREADS=1 TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1 \
	  ./build/tsan/tests/tamr_render_tests --gtest_filter='$(TSAN_RENDER_TESTS)'

# The container reader's libFuzzer target (clang, ASan + UBSan), run briefly from a valid seed
# and the kept regression inputs. A crash leaves its input in tests/store/regressions/ and fails.
FUZZ_SECONDS ?= 20
test-fuzz: setup
	@cmake -S . -B build/fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang-14 \
	  -DCMAKE_CXX_COMPILER=clang++-14 -DTAMR_SANITIZE=address,undefined -DTAMR_BUILD_FUZZ=ON \
	  -DTAMR_BUILD_TESTS=OFF -DTAMR_BUILD_BENCH=OFF -DTAMR_BUILD_APPS=OFF -DTAMR_WITH_PYTHON=OFF $(CMAKE_FLAGS) >/dev/null
	@cmake --build build/fuzz -j $(JOBS) --target tamr_fuzz_container
	@mkdir -p build/fuzz/corpus tests/store/regressions
	TAMR_FUZZ_SEED=build/fuzz/corpus/seed.tamr ./build/fuzz/fuzz/tamr_fuzz_container
	ASAN_OPTIONS=detect_leaks=1 ./build/fuzz/fuzz/tamr_fuzz_container -max_total_time=$(FUZZ_SECONDS) \
	  -artifact_prefix=tests/store/regressions/ -print_final_stats=1 build/fuzz/corpus tests/store/regressions

# The build with every optional component OFF (docs/build.md): only a compiler, CMake,
# OpenBLAS/LAPACKE, zstd, xxhash, CLI11, fmt and nlohmann-json (and GoogleTest for the tests).
# It still compresses, extracts, evaluates and passes its tests; the commands and formats it
# lacks name their options (tests/apps/components_test.cpp). -O1: it is built for its tests.
MINIMAL_OPTIONS = -DTAMR_WITH_GL=OFF -DTAMR_WITH_VIEWER=OFF -DTAMR_WITH_HDF5=OFF -DTAMR_WITH_TIFF=OFF \
  -DTAMR_WITH_ZFP=OFF -DTAMR_WITH_PNG=OFF -DTAMR_WITH_ZLIB=OFF -DTAMR_WITH_PYTHON=OFF -DTAMR_WITH_MPI=OFF
test-minimal: setup
	@cmake -S . -B build/minimal -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS_RELEASE=-O1 $(MINIMAL_OPTIONS) \
	  -DTAMR_BUILD_BENCH=OFF $(CMAKE_FLAGS) >/dev/null
	@cmake --build build/minimal -j $(JOBS)
	ctest --test-dir build/minimal --output-on-failure -j $(JOBS)

bench: build
	./build/release/bench/tamr_bench_tucker --benchmark_counters_tabular=true

clean:
	rm -rf build
