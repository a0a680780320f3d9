#pragma once

#include "tamr/config.hpp"

namespace tamr {

/// The release of tamr: the `project(VERSION)` in CMakeLists.txt.
inline constexpr const char* kVersion = TAMR_VERSION;

}  // namespace tamr
