find_package(GTest REQUIRED)
include(GoogleTest)

# tamr_add_test_suite(NAME SOURCES ... LIBS ...): one GoogleTest program per module.
function(tamr_add_test_suite name)
  cmake_parse_arguments(ARG "" "FILTER" "SOURCES;LIBS" ${ARGN})
  if(NOT ARG_FILTER)
    set(ARG_FILTER "*")
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE TAMR_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data"
                                             TAMR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_FILTER ${ARG_FILTER} PROPERTIES LABELS unit)
endfunction()

tamr_add_test_suite(tamr_core_tests
  SOURCES core/dtype_test.cpp core/min_max_test.cpp core/thread_pool_test.cpp core/communicator_test.cpp
  LIBS tamr::core)

tamr_add_test_suite(tamr_tensor_tests
  SOURCES tensor/tensor_test.cpp tensor/blas_test.cpp tensor/lapack_test.cpp tensor/ttm_test.cpp
          tensor/unfolding_test.cpp
  LIBS tamr::tensor)

tamr_add_test_suite(tamr_tucker_tests
  SOURCES tucker/hosvd_test.cpp tucker/hooi_test.cpp tucker/cp_als_test.cpp tucker/reconstruct_test.cpp
          tucker/truncation_test.cpp tucker/model_io_test.cpp
  LIBS tamr::tucker)

tamr_add_test_suite(tamr_codec_tests
  SOURCES codec/quantization_scheme_test.cpp codec/quantizer_test.cpp codec/brick_payload_test.cpp
          codec/range_coder_test.cpp codec/coefficient_coder_test.cpp codec/step_quantizer_test.cpp codec/step_search_test.cpp
          codec/coded_payload_test.cpp codec/brick_floor_test.cpp codec/brick_residual_test.cpp
  LIBS tamr::codec)

# A format's tests where its component is built (tests/apps/components_test.cpp checks the
# message of each one that is not).
set(volume_test_sources volume/raw_test.cpp volume/source_test.cpp volume/nrrd_test.cpp volume/nifti_test.cpp
    volume/metaimage_test.cpp volume/synthetic_test.cpp volume/hostile_input_test.cpp
    volume/block_average_test.cpp volume/array_source_test.cpp volume/slab_sample_test.cpp)
set(volume_test_libs tamr::volume)
if(TAMR_WITH_ZLIB)
  # The shared volumes are gzip-compressed NRRDs.
  list(APPEND volume_test_sources volume/shared_data_test.cpp)
  list(APPEND volume_test_libs ZLIB::ZLIB)
endif()
if(TAMR_WITH_TIFF)
  list(APPEND volume_test_sources volume/tiff_test.cpp)
  list(APPEND volume_test_libs TIFF::TIFF)
endif()
if(TAMR_WITH_HDF5)
  list(APPEND volume_test_sources volume/hdf5_test.cpp)
  list(APPEND volume_test_libs HDF5::HDF5)
endif()
if(TAMR_WITH_ZFP)
  list(APPEND volume_test_sources volume/zfp_stream_test.cpp)
endif()
tamr_add_test_suite(tamr_volume_tests
  SOURCES ${volume_test_sources}
  FILTER "-FetchedCranium.*"
  LIBS ${volume_test_libs})

tamr_add_test_suite(tamr_hierarchy_tests
  SOURCES hierarchy/octree_test.cpp hierarchy/bricked_builder_test.cpp hierarchy/global_builder_test.cpp
          hierarchy/coded_builder_test.cpp
  LIBS tamr::decode tamr::eval)

tamr_add_test_suite(tamr_decode_tests
  SOURCES decode/brick_decoder_test.cpp decode/brick_cache_test.cpp decode/decode_batch_test.cpp
  LIBS tamr::decode)

tamr_add_test_suite(tamr_store_tests
  SOURCES store/container_test.cpp store/hostile_container_test.cpp store/distributed_writer_test.cpp
          store/distributed_global_test.cpp
  LIBS tamr::store tamr::decode)

if(TAMR_WITH_GL)
  tamr_add_test_suite(tamr_render_tests
    SOURCES render/raycaster_test.cpp render/lod_selection_test.cpp render/volume_renderer_test.cpp render/render_files_test.cpp
    LIBS tamr::render tamr::decode)

  tamr_add_test_suite(tamr_view_state_tests
    SOURCES view/viewer_state_test.cpp
    LIBS tamr::view)
endif()

set(eval_test_sources eval/metrics_test.cpp eval/quantization_study_test.cpp eval/wavelet_test.cpp eval/studies_test.cpp)
if(TAMR_WITH_ZFP)
  list(APPEND eval_test_sources eval/zfp_codec_test.cpp)
endif()
tamr_add_test_suite(tamr_eval_tests
  SOURCES ${eval_test_sources}
  LIBS tamr::eval)

tamr_add_test_suite(tamr_api_tests
  SOURCES api/container_test.cpp api/compress_test.cpp
  LIBS tamr::api tamr::eval)

if(TAMR_WITH_ZLIB)
# The Cranium CT fetched from Debian's invesalius-examples (scripts/fetch_cranium.sh): skipped
# (exit 3) when the package cannot be had; the comparison test then skips too.
set(TAMR_FETCHED_CRANIUM ${CMAKE_BINARY_DIR}/data/cranium.nrrd)
add_test(NAME fetch_cranium COMMAND ${PROJECT_SOURCE_DIR}/scripts/fetch_cranium.sh ${TAMR_FETCHED_CRANIUM})
set_tests_properties(fetch_cranium PROPERTIES FIXTURES_SETUP cranium SKIP_RETURN_CODE 3 LABELS data)
add_test(NAME SharedData.FetchedCraniumEqualsTheSharedCopy
         COMMAND tamr_volume_tests --gtest_filter=FetchedCranium.*)
set_tests_properties(SharedData.FetchedCraniumEqualsTheSharedCopy PROPERTIES FIXTURES_REQUIRED cranium LABELS data
                     ENVIRONMENT TAMR_FETCHED_CRANIUM=${TAMR_FETCHED_CRANIUM})
endif()

# Every public header of the modules this build has compiles on its own (STYLE.md, "Tests").
set(TAMR_PUBLIC_HEADERS tamr.hpp)
foreach(module ${TAMR_MODULES})
  file(GLOB module_headers RELATIVE ${PROJECT_SOURCE_DIR}/include/tamr ${PROJECT_SOURCE_DIR}/include/tamr/${module}/*.hpp)
  list(APPEND TAMR_PUBLIC_HEADERS ${module_headers})
endforeach()
set(header_sources "")
foreach(header ${TAMR_PUBLIC_HEADERS})
  string(REPLACE "/" "_" stem ${header})
  set(source ${CMAKE_CURRENT_BINARY_DIR}/headers/${stem}.cpp)
  file(GENERATE OUTPUT ${source} CONTENT "#include \"tamr/${header}\"\n")
  list(APPEND header_sources ${source})
endforeach()
add_library(tamr_header_check OBJECT ${header_sources})
target_include_directories(tamr_header_check PRIVATE ${PROJECT_SOURCE_DIR}/include ${PROJECT_BINARY_DIR}/include)
target_compile_options(tamr_header_check PRIVATE -Wall -Wextra -Wpedantic -Werror)

if(TAMR_BUILD_APPS)
  tamr_add_test_suite(tamr_cli_tests
    SOURCES apps/cli_test.cpp apps/cli_hardening_test.cpp apps/cli_coded_test.cpp apps/components_test.cpp
    LIBS tamr::tamr nlohmann_json::nlohmann_json)
  target_compile_definitions(tamr_cli_tests PRIVATE TAMR_EXECUTABLE="$<TARGET_FILE:tamr>")
  add_dependencies(tamr_cli_tests tamr)
  if(TAMR_WITH_VIEWER)
    tamr_add_test_suite(tamr_view_tests
      SOURCES apps/view_test.cpp
      LIBS tamr::render)
    target_compile_definitions(tamr_view_tests PRIVATE TAMR_EXECUTABLE="$<TARGET_FILE:tamr>")
    add_dependencies(tamr_view_tests tamr)
  endif()
endif()

# Distributed builds under a real mpirun (docs/cluster.md).
if(TAMR_BUILD_APPS AND TAMR_WITH_MPI)
  if(NOT MPIEXEC_EXECUTABLE)
    message(FATAL_ERROR "tamr: TAMR_WITH_MPI is ON but mpirun was not found: install openmpi-bin (scripts/setup.sh)")
  endif()
  add_test(NAME mpi.MpirunBuildsTheSingleProcessContainer
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/apps/mpi_test.sh $<TARGET_FILE:tamr> ${MPIEXEC_EXECUTABLE})
  set_tests_properties(mpi.MpirunBuildsTheSingleProcessContainer PROPERTIES LABELS mpi TIMEOUT 300 RUN_SERIAL TRUE)
endif()

# A tiled build within an address-space limit (ulimit -v): not under the sanitizers.
if(TAMR_BUILD_APPS AND NOT TAMR_SANITIZE)
  add_test(NAME memory.TiledBuildWithinAnAddressSpaceLimit
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/apps/memory_bound_test.sh $<TARGET_FILE:tamr>)
  set_tests_properties(memory.TiledBuildWithinAnAddressSpaceLimit PROPERTIES LABELS memory TIMEOUT 300)
endif()

# The installed package from outside: install this build, build tests/package against it, run.
if(TAMR_BUILD_APPS)
  add_test(NAME package.OutsideProjectBuildsAgainstTheInstall
           COMMAND ${CMAKE_COMMAND} -DBUILD=${CMAKE_BINARY_DIR} -DWORK=${CMAKE_BINARY_DIR}/package-test
                   -DSOURCE=${CMAKE_CURRENT_SOURCE_DIR}/package -DGENERATOR=${CMAKE_GENERATOR}
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/package/run_package_test.cmake)
  set_tests_properties(package.OutsideProjectBuildsAgainstTheInstall PROPERTIES LABELS package TIMEOUT 600)
endif()
