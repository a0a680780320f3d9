# Fuzz targets, built with clang (-DTAMR_BUILD_FUZZ=ON, see `make test-fuzz`).
add_executable(tamr_fuzz_container container_fuzzer.cpp)
target_compile_options(tamr_fuzz_container PRIVATE -fsanitize=fuzzer)
target_link_options(tamr_fuzz_container PRIVATE -fsanitize=fuzzer)
target_link_libraries(tamr_fuzz_container PRIVATE tamr::decode tamr::store tamr::codec)
# The byte editor shared with the store tests (re-seals the checksums).
target_include_directories(tamr_fuzz_container PRIVATE ${PROJECT_SOURCE_DIR}/tests)
