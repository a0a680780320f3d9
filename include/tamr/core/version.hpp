#pragma once

namespace tamr {

/// The release of tamr; also the `project(VERSION)` in CMakeLists.txt.
inline constexpr const char* kVersion = "0.1.0";

}  // namespace tamr
