#pragma once
// The small model file written by `tamr decompose -o` and read by `tamr reconstruct`
// (format: docs/model_format.md). Little endian, float32 coefficients, checksummed.

#include <filesystem>

#include "tamr/core/dtype.hpp"
#include "tamr/tucker/cp_model.hpp"
#include "tamr/tucker/tucker_model.hpp"

namespace tamr {

enum class ModelKind : std::uint8_t { tucker = 1, cp = 2 };

/// A model with what `reconstruct` needs to write the volume back in its original type.
struct ModelFile {
    ModelKind kind = ModelKind::tucker;
    DType source_type = DType::f32;  ///< sample type of the decomposed volume
    double value_min = 0;            ///< value range of the decomposed volume
    double value_max = 0;
    TuckerModel<float> tucker;  ///< set when kind == tucker
    CpModel<float> cp;          ///< set when kind == cp
};

/// Writes to a temporary file next to `path` and renames it, so an interrupted write never
/// leaves a partial file under the final name. Throws IoError.
void write_model(const std::filesystem::path& path, const ModelFile& model);

/// Reads and validates every field (magic, version, kind, order, dims, ranks, sizes,
/// checksum). Throws FormatError naming the field, IoError if the file cannot be read.
ModelFile read_model(const std::filesystem::path& path);

}  // namespace tamr
