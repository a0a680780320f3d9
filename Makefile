# The README's two commands. Both install what is missing (scripts/setup.sh, Debian packages),
# then build Release into build/release.
#   make demo   builds and runs the main job on the embedded default dataset
#   make test   builds and runs the whole test suite, plus the unit tests under ASan + UBSan
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=

.PHONY: all demo test setup build build-sanitize test-sanitize bench clean

all: build

setup:
	@bash scripts/setup.sh

build: setup
	@cmake -S . -B build/release -G Ninja -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS) >/dev/null
	@cmake --build build/release -j $(JOBS)

demo: build
	./build/release/src/apps/tamr demo

test: build test-sanitize
	ctest --test-dir build/release --output-on-failure -j $(JOBS)

build-sanitize: setup
	@cmake -S . -B build/sanitize -G Ninja -DCMAKE_BUILD_TYPE=Debug -DTAMR_SANITIZE=address,undefined \
	  -DTAMR_BUILD_BENCH=OFF $(CMAKE_FLAGS) >/dev/null
	@cmake --build build/sanitize -j $(JOBS)

# Every ASan (leaks included) and UBSan finding is fatal.
test-sanitize: build-sanitize
	ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	  ctest --test-dir build/sanitize --output-on-failure -j $(JOBS) -L unit

bench: build
	./build/release/bench/tamr_bench_tucker --benchmark_counters_tabular=true

clean:
	rm -rf build
