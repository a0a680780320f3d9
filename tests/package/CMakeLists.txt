# An outside project that uses an installed tamr: what a user's CMakeLists.txt holds. The test
# suite configures it against `cmake --install` of the build (run_package_test.cmake); it never
# sees tamr's source tree.
cmake_minimum_required(VERSION 3.25)
project(tamr_package_example LANGUAGES CXX)

find_package(tamr 0.1 REQUIRED COMPONENTS api decode)

add_executable(tamr_example example.cpp)
target_link_libraries(tamr_example PRIVATE tamr::api)
