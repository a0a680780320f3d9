# cmake --install BUILD --prefix P: the tamr executable, the public headers of the modules this
# build has, the libraries and the CMake package (find_package(tamr COMPONENTS decode ...)).
include(CMakePackageConfigHelpers)

set(TAMR_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/tamr)
set(tamr_targets tamr_all)
foreach(module ${TAMR_MODULES})
  list(APPEND tamr_targets tamr_${module})
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/tamr/${module} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/tamr)
endforeach()
install(FILES ${PROJECT_SOURCE_DIR}/include/tamr/tamr.hpp ${PROJECT_BINARY_DIR}/include/tamr/config.hpp
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/tamr)
install(TARGETS ${tamr_targets} EXPORT tamrTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT tamrTargets NAMESPACE tamr:: DESTINATION ${TAMR_INSTALL_CMAKEDIR})

set(TAMR_PACKAGE_MODULES ${TAMR_MODULES})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/tamrConfig.cmake.in ${PROJECT_BINARY_DIR}/tamrConfig.cmake
                              INSTALL_DESTINATION ${TAMR_INSTALL_CMAKEDIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/tamrConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/tamrConfig.cmake ${PROJECT_BINARY_DIR}/tamrConfigVersion.cmake
        DESTINATION ${TAMR_INSTALL_CMAKEDIR})
