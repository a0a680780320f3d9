tamr_add_module(core
  SOURCES core/dtype.cpp core/log.cpp core/thread_pool.cpp core/progress.cpp core/temporary_file.cpp
  DEPENDS Threads::Threads)

tamr_add_module(tensor
  SOURCES tensor/shape.cpp tensor/blas.cpp tensor/lapack.cpp tensor/ttm.cpp tensor/unfolding.cpp
          tensor/norms.cpp tensor/blas_kernel.cpp
  DEPENDS tamr::core
  PRIVATE_DEPENDS PkgConfig::OPENBLAS ${LAPACKE_LIBRARY})
# The BLAS and LAPACKE libraries must follow the static library on the link line.
target_link_libraries(tamr_tensor INTERFACE PkgConfig::OPENBLAS ${LAPACKE_LIBRARY})

tamr_add_module(tucker
  SOURCES tucker/tucker_model.cpp tucker/cp_model.cpp tucker/hosvd.cpp tucker/hooi.cpp
          tucker/cp_als.cpp tucker/reconstruct.cpp tucker/model_io.cpp
  DEPENDS tamr::tensor)

pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
tamr_add_module(codec
  SOURCES codec/quantization_scheme.cpp codec/linear_quantizer.cpp codec/log_quantizer.cpp codec/bit_packing.cpp
          codec/brick_payload.cpp codec/range_coder.cpp codec/coefficient_coder.cpp codec/step_quantizer.cpp codec/step_search.cpp
  DEPENDS tamr::tucker
  PRIVATE_DEPENDS PkgConfig::ZSTD)
target_link_libraries(tamr_codec INTERFACE PkgConfig::ZSTD)

find_package(zfp REQUIRED)
tamr_add_module(volume
  SOURCES volume/volume_info.cpp volume/volume_source.cpp volume/volume_sink.cpp volume/raw.cpp
          volume/nrrd.cpp volume/nifti.cpp volume/metaimage.cpp volume/tiff.cpp volume/hdf5.cpp
          volume/open_volume.cpp volume/synthetic.cpp volume/zfp_stream.cpp
  DEPENDS tamr::tensor
  PRIVATE_DEPENDS ZLIB::ZLIB TIFF::TIFF HDF5::HDF5 zfp::zfp)
target_link_libraries(tamr_volume INTERFACE zfp::zfp)

tamr_add_module(hierarchy
  SOURCES hierarchy/octree.cpp hierarchy/bricked_builder.cpp hierarchy/global_hooi.cpp hierarchy/global_bases.cpp
          hierarchy/global_builder.cpp
  DEPENDS tamr::codec tamr::volume)

find_library(XXHASH_LIBRARY NAMES xxhash REQUIRED)
tamr_add_module(store
  SOURCES store/container.cpp store/build_header.cpp store/payload_check.cpp
  DEPENDS tamr::hierarchy
  PRIVATE_DEPENDS ${XXHASH_LIBRARY})
target_link_libraries(tamr_store INTERFACE ${XXHASH_LIBRARY})

tamr_add_module(decode
  SOURCES decode/extract.cpp decode/brick_decoder.cpp decode/brick_cache.cpp
  DEPENDS tamr::store)

find_package(PNG REQUIRED)
pkg_check_modules(EPOXY REQUIRED IMPORTED_TARGET epoxy)
find_package(nlohmann_json REQUIRED)
tamr_add_module(render
  SOURCES render/render_types.cpp render/cpu_raycaster.cpp render/gl_context.cpp render/gl_raycaster.cpp
          render/lod_selection.cpp render/raycast_pass.cpp render/brick_atlas.cpp render/gpu_reconstruct.cpp
          render/volume_renderer.cpp render/render_files.cpp
  DEPENDS tamr::decode
  PRIVATE_DEPENDS PkgConfig::EPOXY PNG::PNG nlohmann_json::nlohmann_json)
target_link_libraries(tamr_render INTERFACE PkgConfig::EPOXY PNG::PNG)

tamr_add_module(eval
  SOURCES eval/metrics.cpp eval/bar_chart.cpp eval/quantization_study.cpp eval/zfp_codec.cpp eval/wavelet.cpp eval/line_chart.cpp eval/studies.cpp
  DEPENDS tamr::render tamr::hierarchy
  PRIVATE_DEPENDS fmt::fmt zfp::zfp)
# zfp must follow the static library on the link line.
target_link_libraries(tamr_eval INTERFACE zfp::zfp)

tamr_add_module(view
  SOURCES view/viewer_state.cpp
  DEPENDS tamr::render)

# Everything of tamr in one target.
add_library(tamr_all INTERFACE)
add_library(tamr::tamr ALIAS tamr_all)
target_link_libraries(tamr_all INTERFACE tamr::core tamr::tensor tamr::tucker tamr::codec tamr::volume tamr::hierarchy tamr::store
  tamr::decode tamr::eval tamr::render tamr::view)
