# cmake -DBUILD=<tamr build dir> -DWORK=<scratch dir> -DSOURCE=<this dir> [-DGENERATOR=Ninja] -P run_package_test.cmake
# Installs the build into WORK/prefix, configures and builds the outside project against it
# (CMAKE_PREFIX_PATH only: no path into tamr's tree), runs its example.
file(REMOVE_RECURSE ${WORK})
execute_process(COMMAND ${CMAKE_COMMAND} --install ${BUILD} --prefix ${WORK}/prefix RESULT_VARIABLE rc OUTPUT_QUIET)
if(rc)
  message(FATAL_ERROR "cmake --install failed: ${rc}")
endif()
foreach(file ${WORK}/prefix/bin/tamr ${WORK}/prefix/include/tamr/tamr.hpp ${WORK}/prefix/include/tamr/config.hpp
        ${WORK}/prefix/lib/cmake/tamr/tamrConfig.cmake)
  if(NOT EXISTS ${file})
    message(FATAL_ERROR "not installed: ${file}")
  endif()
endforeach()
if(NOT GENERATOR)
  set(GENERATOR "Unix Makefiles")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -S ${SOURCE} -B ${WORK}/build -G ${GENERATOR} -DCMAKE_BUILD_TYPE=Release
                        -DCMAKE_PREFIX_PATH=${WORK}/prefix RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "the outside project did not configure against the installed package")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --build ${WORK}/build RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "the outside project did not build against the installed package")
endif()
execute_process(COMMAND ${WORK}/build/tamr_example ${WORK}/example.tamr RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "the example failed: ${rc}")
endif()
# A component the installation lacks fails at configure time with a message.
file(WRITE ${WORK}/missing/CMakeLists.txt "cmake_minimum_required(VERSION 3.25)\nproject(m LANGUAGES CXX)\nfind_package(tamr REQUIRED COMPONENTS warp)\n")
execute_process(COMMAND ${CMAKE_COMMAND} -S ${WORK}/missing -B ${WORK}/missing/build -DCMAKE_PREFIX_PATH=${WORK}/prefix
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc OR NOT err MATCHES "no component 'warp'")
  message(FATAL_ERROR "asking for a missing component did not fail clearly: ${err}")
endif()
# The installed executable runs (static by default; shared builds find their libraries by rpath).
execute_process(COMMAND ${WORK}/prefix/bin/tamr info ${WORK}/example.tamr RESULT_VARIABLE rc OUTPUT_QUIET)
if(rc)
  message(FATAL_ERROR "the installed tamr did not run: ${rc}")
endif()
# The Python package, where this build has it: importable from the prefix alone.
if(EXISTS ${WORK}/prefix/lib/python3/dist-packages/tamr AND EXISTS /usr/bin/python3)
  execute_process(COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${WORK}/prefix/lib/python3/dist-packages PYTHONDONTWRITEBYTECODE=1
                          /usr/bin/python3 -c "import tamr, sys; c = tamr.open(sys.argv[1]); assert c.read(level=1).shape == c.shape(1)"
                          ${WORK}/example.tamr
                  RESULT_VARIABLE rc)
  if(rc)
    message(FATAL_ERROR "the installed Python package did not import or read")
  endif()
endif()
message(STATUS "tamr package: installed, found, built against and run")
