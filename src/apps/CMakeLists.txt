find_package(CLI11 REQUIRED)

set(app_sources main.cpp cli_common.cpp cmd_decompose.cpp cmd_reconstruct.cpp cmd_demo.cpp cmd_info.cpp cmd_convert.cpp
    cmd_eval.cpp cmd_synth.cpp cmd_compress.cpp cmd_extract.cpp cmd_bench.cpp cmd_unsupported.cpp)
set(app_libraries tamr::tamr CLI11::CLI11 nlohmann_json::nlohmann_json fmt::fmt)
if(TAMR_WITH_GL)
  list(APPEND app_sources cmd_render.cpp)
  # The viewer and the render command call GL themselves (a shared tamr_render does not pass
  # its libepoxy on).
  list(APPEND app_libraries PkgConfig::EPOXY)
endif()
if(TAMR_WITH_VIEWER)
  # The viewer's window and panels: GLFW and Dear ImGui (Debian's libimgui-dev carries the GLFW
  # and OpenGL 3 backends).
  pkg_check_modules(GLFW IMPORTED_TARGET glfw3)
  pkg_check_modules(IMGUI IMPORTED_TARGET imgui)
  tamr_require(TAMR_WITH_VIEWER GLFW_FOUND "GLFW (libglfw3-dev)")
  tamr_require(TAMR_WITH_VIEWER IMGUI_FOUND "Dear ImGui (libimgui-dev)")
  list(APPEND app_sources cmd_view.cpp)
  list(APPEND app_libraries PkgConfig::IMGUI PkgConfig::GLFW ${CMAKE_DL_LIBS})
endif()

add_executable(tamr ${app_sources})
target_compile_options(tamr PRIVATE -Wall -Wextra -Wpedantic)
target_link_libraries(tamr PRIVATE ${app_libraries})
# An installed tamr finds its shared libraries next to it (../lib).
set_target_properties(tamr PROPERTIES INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
install(TARGETS tamr RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
