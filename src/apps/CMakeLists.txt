find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)

add_executable(tamr main.cpp cli_common.cpp cmd_decompose.cpp cmd_reconstruct.cpp cmd_demo.cpp cmd_info.cpp cmd_convert.cpp cmd_eval.cpp cmd_synth.cpp cmd_compress.cpp cmd_extract.cpp cmd_bench.cpp cmd_render.cpp)
target_compile_options(tamr PRIVATE -Wall -Wextra -Wpedantic)
target_link_libraries(tamr PRIVATE tamr::tamr CLI11::CLI11 nlohmann_json::nlohmann_json fmt::fmt)
