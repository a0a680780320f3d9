# The modules of DESIGN.md in dependency order. Optional components (CMakeLists.txt) decide
# which formats and modules are built; a format that is not gets a stub that throws
# tamr::Unsupported naming its option (volume/unsupported_formats.cpp).

tamr_add_module(core
  SOURCES core/dtype.cpp core/min_max.cpp core/log.cpp core/thread_pool.cpp core/progress.cpp core/temporary_file.cpp core/communicator.cpp
  DEPENDS Threads::Threads)

tamr_add_module(tensor
  SOURCES tensor/shape.cpp tensor/blas.cpp tensor/lapack.cpp tensor/ttm.cpp tensor/unfolding.cpp
          tensor/norms.cpp tensor/blas_kernel.cpp
  DEPENDS tamr::core
  PRIVATE_DEPENDS PkgConfig::OPENBLAS ${LAPACKE_LIBRARY})
# The BLAS and LAPACKE libraries must follow the static library on the link line.
target_link_libraries(tamr_tensor INTERFACE $<BUILD_INTERFACE:PkgConfig::OPENBLAS> $<BUILD_INTERFACE:${LAPACKE_LIBRARY}>)

tamr_add_module(tucker
  SOURCES tucker/tucker_model.cpp tucker/cp_model.cpp tucker/hosvd.cpp tucker/hooi.cpp
          tucker/cp_als.cpp tucker/reconstruct.cpp tucker/model_io.cpp
  DEPENDS tamr::tensor)

pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
tamr_add_module(codec
  SOURCES codec/quantization_scheme.cpp codec/linear_quantizer.cpp codec/log_quantizer.cpp codec/bit_packing.cpp
          codec/brick_payload.cpp codec/range_coder.cpp codec/coefficient_coder.cpp codec/step_quantizer.cpp codec/step_search.cpp
          codec/brick_floor.cpp codec/brick_residual.cpp
  DEPENDS tamr::tucker
  PRIVATE_DEPENDS PkgConfig::ZSTD)
# A residual's base is the same floats in every encoder and decoder: no fused multiply-add.
set_source_files_properties(codec/brick_residual.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)

# RGBA images and PNG files, below the renderer and the evaluation.
tamr_add_module(image
  SOURCES image/png.cpp
  DEPENDS tamr::core
  PRIVATE_DEPENDS $<$<BOOL:${TAMR_WITH_PNG}>:PNG::PNG>)

set(volume_sources volume/volume_info.cpp volume/volume_source.cpp volume/volume_sink.cpp volume/raw.cpp
    volume/nrrd.cpp volume/nifti.cpp volume/metaimage.cpp volume/open_volume.cpp volume/synthetic.cpp
    volume/block_average.cpp volume/array_source.cpp volume/slab_sample.cpp volume/unsupported_formats.cpp)
if(TAMR_WITH_TIFF)
  list(APPEND volume_sources volume/tiff.cpp)
endif()
if(TAMR_WITH_HDF5)
  list(APPEND volume_sources volume/hdf5.cpp)
endif()
if(TAMR_WITH_ZFP)
  list(APPEND volume_sources volume/zfp_stream.cpp)
endif()
tamr_add_module(volume
  SOURCES ${volume_sources}
  DEPENDS tamr::tensor
  PRIVATE_DEPENDS $<$<BOOL:${TAMR_WITH_ZLIB}>:ZLIB::ZLIB> $<$<BOOL:${TAMR_WITH_TIFF}>:TIFF::TIFF>
                  ${TAMR_HDF5_LIBRARIES} ${TAMR_ZFP_LIBRARY})
if(TAMR_WITH_HDF5)
  target_include_directories(tamr_volume PRIVATE ${HDF5_C_INCLUDE_DIRS})
  target_compile_definitions(tamr_volume PRIVATE ${HDF5_C_DEFINITIONS})
endif()
if(TAMR_WITH_ZFP)
  target_include_directories(tamr_volume PRIVATE $<TARGET_PROPERTY:zfp::zfp,INTERFACE_INCLUDE_DIRECTORIES>)
endif()

tamr_add_module(hierarchy
  SOURCES hierarchy/octree.cpp hierarchy/bricked_builder.cpp hierarchy/global_hooi.cpp hierarchy/global_bases.cpp
          hierarchy/global_builder.cpp hierarchy/lod_geometry.cpp hierarchy/level_slices.cpp
  DEPENDS tamr::codec tamr::volume)

find_library(XXHASH_LIBRARY NAMES xxhash REQUIRED)
tamr_add_module(store
  SOURCES store/container.cpp store/build_header.cpp store/payload_check.cpp store/distributed_writer.cpp
  DEPENDS tamr::hierarchy
  PRIVATE_DEPENDS ${XXHASH_LIBRARY} PkgConfig::ZSTD)

tamr_add_module(decode
  SOURCES decode/extract.cpp decode/brick_decoder.cpp decode/brick_cache.cpp
  DEPENDS tamr::store)

# The stable facade (include/tamr/tamr.hpp, docs/api.md): open, read, compress.
tamr_add_module(api
  SOURCES api/container.cpp api/compress.cpp
  DEPENDS tamr::decode
  PRIVATE_DEPENDS fmt::fmt nlohmann_json::nlohmann_json)

tamr_add_module(eval
  SOURCES eval/metrics.cpp eval/bar_chart.cpp eval/quantization_study.cpp eval/zfp_codec.cpp eval/wavelet.cpp
          eval/line_chart.cpp eval/studies.cpp
  DEPENDS tamr::api tamr::image
  PRIVATE_DEPENDS fmt::fmt ${TAMR_ZFP_LIBRARY})
if(TAMR_WITH_ZFP)
  target_include_directories(tamr_eval PRIVATE $<TARGET_PROPERTY:zfp::zfp,INTERFACE_INCLUDE_DIRECTORIES>)
endif()

if(TAMR_WITH_GL)
  tamr_add_module(render
    SOURCES render/render_types.cpp render/cpu_raycaster.cpp render/gl_context.cpp render/gl_raycaster.cpp
            render/lod_selection.cpp render/raycast_pass.cpp render/brick_atlas.cpp render/gpu_reconstruct.cpp
            render/volume_renderer.cpp render/render_files.cpp
    DEPENDS tamr::decode tamr::image
    PRIVATE_DEPENDS PkgConfig::EPOXY nlohmann_json::nlohmann_json)

  tamr_add_module(view
    SOURCES view/viewer_state.cpp
    DEPENDS tamr::render)
endif()

# Distributed builds (docs/cluster.md): MPI behind core/communicator.hpp. Linked by file, as
# HDF5: an installed tamr needs no FindMPI in its users' projects.
if(TAMR_WITH_MPI)
  tamr_add_module(mpi
    SOURCES mpi/mpi_session.cpp
    DEPENDS tamr::core
    PRIVATE_DEPENDS ${MPI_C_LIBRARIES})
  target_include_directories(tamr_mpi PRIVATE ${MPI_C_INCLUDE_DIRS})
  target_compile_options(tamr_mpi PRIVATE ${MPI_C_COMPILE_OPTIONS})
  target_compile_definitions(tamr_mpi PRIVATE OMPI_SKIP_MPICXX=1 MPICH_SKIP_MPICXX=1)
endif()

# Everything of tamr this build has in one target (tamr::tamr).
add_library(tamr_all INTERFACE)
add_library(tamr::tamr ALIAS tamr_all)
set_target_properties(tamr_all PROPERTIES EXPORT_NAME tamr)
foreach(module ${TAMR_MODULES})
  target_link_libraries(tamr_all INTERFACE tamr::${module})
endforeach()
