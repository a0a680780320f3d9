add_executable(tamr_bench_tucker tucker_bench.cpp)
target_link_libraries(tamr_bench_tucker PRIVATE tamr::tamr benchmark::benchmark)
add_executable(tamr_bench_codec codec_bench.cpp)
target_link_libraries(tamr_bench_codec PRIVATE tamr::tamr benchmark::benchmark)
