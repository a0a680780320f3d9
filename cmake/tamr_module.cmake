# tamr_add_module(NAME SOURCES ... DEPENDS ...): one static library per module of DESIGN.md,
# target tamr_<name>, alias tamr::<name>, public headers under include/tamr/<name>/.
function(tamr_add_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPENDS;PRIVATE_DEPENDS" ${ARGN})
  add_library(tamr_${name} STATIC ${ARG_SOURCES})
  add_library(tamr::${name} ALIAS tamr_${name})
  target_include_directories(tamr_${name} PUBLIC ${PROJECT_SOURCE_DIR}/include)
  target_compile_options(tamr_${name} PRIVATE -Wall -Wextra -Wpedantic)
  target_link_libraries(tamr_${name} PUBLIC ${ARG_DEPENDS} PRIVATE ${ARG_PRIVATE_DEPENDS})
  set_target_properties(tamr_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
endfunction()
