# The Python module (docs/python.md): the extension tamr._tamr over the facade (tamr::api) and the
# package around it, laid out in the build tree as it is installed, so that
# PYTHONPATH=<build>/python python3 -c "import tamr" works without installing.
set(TAMR_PYTHON_PACKAGE_DIR ${CMAKE_BINARY_DIR}/python/tamr)
set(TAMR_PYTHON_FILES __init__.py)

# NO_EXTRAS: without pybind11's -flto, which gains nothing for one file over libraries built
# without it and has the linker warn on every build; stripped as pybind11 would.
pybind11_add_module(_tamr NO_EXTRAS src/tamr_module.cpp)
if(CMAKE_BUILD_TYPE MATCHES "^(Release|MinSizeRel)$")
  pybind11_strip(_tamr)
endif()
target_link_libraries(_tamr PRIVATE tamr::api)
target_compile_options(_tamr PRIVATE -Wall -Wextra -Wpedantic)
# $<1:...> keeps multi-config generators from adding a configuration folder.
set_target_properties(_tamr PROPERTIES LIBRARY_OUTPUT_DIRECTORY $<1:${TAMR_PYTHON_PACKAGE_DIR}>
                                       # installed: P/lib/python3/dist-packages/tamr -> P/lib
                                       INSTALL_RPATH "$ORIGIN/../../..")
# The run path as DT_RPATH, which the loader also searches for the libraries' own dependencies
# (libtamr_api needs libtamr_decode, ...), unlike DT_RUNPATH; the installed libraries have none.
target_link_options(_tamr PRIVATE -Wl,--disable-new-dtags)
foreach(file ${TAMR_PYTHON_FILES})
  configure_file(tamr/${file} ${TAMR_PYTHON_PACKAGE_DIR}/${file} COPYONLY)
endforeach()

# cmake --install BUILD --prefix P: PYTHONPATH=P/lib/python3/dist-packages (Debian's layout).
set(TAMR_PYTHON_INSTALL_DIR ${CMAKE_INSTALL_LIBDIR}/python3/dist-packages/tamr)
install(TARGETS _tamr LIBRARY DESTINATION ${TAMR_PYTHON_INSTALL_DIR})
list(TRANSFORM TAMR_PYTHON_FILES PREPEND tamr/ OUTPUT_VARIABLE tamr_python_sources)
install(FILES ${tamr_python_sources} DESTINATION ${TAMR_PYTHON_INSTALL_DIR})

# Not under sanitizers: an instrumented extension loads only into an interpreter run with the
# sanitizer's runtime preloaded.
if(TAMR_BUILD_TESTS AND NOT TAMR_SANITIZE)
  enable_testing()  # the top level enables it after this directory; add_test needs it now
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import pytest" RESULT_VARIABLE tamr_no_pytest OUTPUT_QUIET ERROR_QUIET)
  if(tamr_no_pytest)
    message(STATUS "tamr: pytest not found for ${Python3_EXECUTABLE} (python3-pytest): python.pytest is not registered")
  else()
    # No bytecode or pytest cache in the source tree; TAMR_EXECUTABLE for the CLI comparisons.
    set(tamr_python_test_environment PYTHONPATH=${CMAKE_BINARY_DIR}/python PYTHONDONTWRITEBYTECODE=1)
    if(TARGET tamr)
      list(APPEND tamr_python_test_environment TAMR_EXECUTABLE=$<TARGET_FILE:tamr>)
    endif()
    add_test(NAME python.pytest
             COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
    set_tests_properties(python.pytest PROPERTIES ENVIRONMENT "${tamr_python_test_environment}" LABELS python TIMEOUT 300)
  endif()
endif()
