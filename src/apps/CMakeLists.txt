find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
# The viewer's window and panels: GLFW and Dear ImGui (Debian's libimgui-dev carries the GLFW
# and OpenGL 3 backends).
pkg_check_modules(GLFW REQUIRED IMPORTED_TARGET glfw3)
pkg_check_modules(IMGUI REQUIRED IMPORTED_TARGET imgui)

add_executable(tamr main.cpp cli_common.cpp cmd_decompose.cpp cmd_reconstruct.cpp cmd_demo.cpp cmd_info.cpp cmd_convert.cpp cmd_eval.cpp cmd_synth.cpp cmd_compress.cpp cmd_extract.cpp cmd_bench.cpp cmd_render.cpp cmd_view.cpp)
target_compile_options(tamr PRIVATE -Wall -Wextra -Wpedantic)
target_link_libraries(tamr PRIVATE tamr::tamr CLI11::CLI11 nlohmann_json::nlohmann_json fmt::fmt PkgConfig::IMGUI PkgConfig::GLFW ${CMAKE_DL_LIBS})
