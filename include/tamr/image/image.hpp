#pragma once
// RGBA8 images and PNG files: what the renderer writes and the evaluation's charts and panels
// write, below both (an evaluation without GL still writes its PNGs).

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace tamr {

/// RGBA8, rows from the top, x fastest.
struct Image {
    std::size_t width = 0, height = 0;
    std::vector<std::uint8_t> rgba;
    /// Fraction of pixels with any colour: a quick "is something there".
    double coverage() const;
};

/// Whether this build reads and writes PNG files (libpng, CMake option TAMR_WITH_PNG).
bool png_supported();

/// Writes an RGBA PNG through a temporary file of its own, renamed when complete. Throws
/// IoError; Unsupported where the build has no PNG support.
void write_png(const std::string& path, const Image& image);

/// Reads any PNG as RGBA8 (for comparing renders). Throws IoError, FormatError; Unsupported
/// where the build has no PNG support.
Image read_png(const std::string& path);

}  // namespace tamr
