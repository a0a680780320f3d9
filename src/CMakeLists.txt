tamr_add_module(core
  SOURCES core/dtype.cpp core/log.cpp core/thread_pool.cpp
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

tamr_add_module(volume
  SOURCES volume/raw.cpp volume/synthetic.cpp
  DEPENDS tamr::tensor)

# Everything of tamr in one target.
add_library(tamr_all INTERFACE)
add_library(tamr::tamr ALIAS tamr_all)
target_link_libraries(tamr_all INTERFACE tamr::core tamr::tensor tamr::tucker tamr::volume)
