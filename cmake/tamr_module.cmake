# tamr_add_module(NAME SOURCES ... DEPENDS ... PRIVATE_DEPENDS ...): one library per module of
# DESIGN.md, target tamr_<name>, alias tamr::<name> (also its name in the installed package),
# public headers under include/tamr/<name>/. Static unless BUILD_SHARED_LIBS; shared libraries
# are versioned (libtamr_<name>.so.<major>).
set(TAMR_MODULES "" CACHE INTERNAL "the modules this build has, in dependency order")
function(tamr_add_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPENDS;PRIVATE_DEPENDS" ${ARGN})
  add_library(tamr_${name} ${ARG_SOURCES})
  add_library(tamr::${name} ALIAS tamr_${name})
  target_include_directories(tamr_${name} PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                                                 $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
                                                 $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_compile_options(tamr_${name} PRIVATE -Wall -Wextra -Wpedantic)
  target_compile_features(tamr_${name} PUBLIC cxx_std_20)
  target_link_libraries(tamr_${name} PUBLIC ${ARG_DEPENDS} PRIVATE ${ARG_PRIVATE_DEPENDS})
  # Installed shared libraries find each other next to themselves.
  set_target_properties(tamr_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME ${name} INSTALL_RPATH "$ORIGIN"
                        VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
  set(TAMR_MODULES ${TAMR_MODULES} ${name} CACHE INTERNAL "")
endfunction()
