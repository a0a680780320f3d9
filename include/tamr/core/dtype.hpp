#pragma once
// Scalar types of volume samples on disk and in memory.

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace tamr {

enum class DType : std::uint8_t { u8, i8, u16, i16, u32, i32, f32, f64 };

/// Bytes per sample (1, 2, 4 or 8).
std::size_t dtype_size(DType type);

/// The CLI spelling: "u8", "i16", "f32", ...
std::string_view dtype_name(DType type);

/// Parses the CLI spelling (also accepts "uint8", "int16", "float", "float32", "double", ...).
/// Throws InvalidArgument naming the accepted spellings.
DType parse_dtype(std::string_view name);

bool dtype_is_float(DType type);

/// The representable range of an integer type; for float types the finite range of the type.
double dtype_lowest(DType type);
double dtype_highest(DType type);

/// `value` as a sample of `type` holds it: integers round to nearest and clamp to their range
/// (as the volume writers store them), floats stay. For errors "as extracted" without writing.
double as_sample(double value, DType type);

}  // namespace tamr
