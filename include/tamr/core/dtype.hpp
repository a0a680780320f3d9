#pragma once
// Scalar types of volume samples on disk and in memory.

#include <cmath>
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

namespace detail {
// The integer types' ranges, in DType's order (the float ones unused here).
inline constexpr double kIntegerRange[6][2] = {{0.0, 255.0},   {-128.0, 127.0},        {0.0, 65535.0},
                                               {-32768.0, 32767.0}, {0.0, 4294967295.0}, {-2147483648.0, 2147483647.0}};
}  // namespace detail

/// `value` as a sample of `type` holds it: integers round to nearest and clamp to their range
/// (as the volume writers store them), floats stay. For errors "as extracted" without writing.
/// Inline: the builders ask it for every voxel they measure.
inline double as_sample(double value, DType type) {
    if (type == DType::f32 || type == DType::f64) return value;
    // std::nearbyint in the default rounding mode (to nearest, ties to even; sign kept) without
    // its library call: below 2^52 adding and taking away 1.5 · 2^52 rounds so, and from 2^52 on
    // a double is an integer already (or not finite).
    const double rounded = std::fabs(value) < 0x1p52 ? std::copysign((value + 0x1.8p52) - 0x1.8p52, value) : value;
    const double* range = detail::kIntegerRange[static_cast<std::size_t>(type)];
    return rounded < range[0] ? range[0] : range[1] < rounded ? range[1] : rounded;  // std::clamp
}

}  // namespace tamr
