#include "tamr/core/dtype.hpp"

#include <algorithm>
#include <cmath>

#include <array>
#include <limits>

#include "tamr/core/error.hpp"

namespace tamr {

namespace {

struct DTypeInfo {
    DType type;
    std::string_view name;
    std::size_t size;
    double lowest;
    double highest;
};

constexpr std::array<DTypeInfo, 8> kTypes{{
    {DType::u8, "u8", 1, 0.0, 255.0},
    {DType::i8, "i8", 1, -128.0, 127.0},
    {DType::u16, "u16", 2, 0.0, 65535.0},
    {DType::i16, "i16", 2, -32768.0, 32767.0},
    {DType::u32, "u32", 4, 0.0, 4294967295.0},
    {DType::i32, "i32", 4, -2147483648.0, 2147483647.0},
    {DType::f32, "f32", 4, -static_cast<double>(std::numeric_limits<float>::max()),
     static_cast<double>(std::numeric_limits<float>::max())},
    {DType::f64, "f64", 8, -std::numeric_limits<double>::max(), std::numeric_limits<double>::max()},
}};

const DTypeInfo& info(DType type) { return kTypes[static_cast<std::size_t>(type)]; }

// as_sample's inline table agrees with this one.
constexpr bool integer_ranges_agree() {
    for (std::size_t t = 0; t < 6; ++t)
        if (kTypes[t].lowest != detail::kIntegerRange[t][0] || kTypes[t].highest != detail::kIntegerRange[t][1]) return false;
    return kTypes[6].type == DType::f32 && kTypes[7].type == DType::f64;
}
static_assert(integer_ranges_agree());

}  // namespace

std::size_t dtype_size(DType type) { return info(type).size; }
std::string_view dtype_name(DType type) { return info(type).name; }
bool dtype_is_float(DType type) { return type == DType::f32 || type == DType::f64; }
double dtype_lowest(DType type) { return info(type).lowest; }
double dtype_highest(DType type) { return info(type).highest; }

DType parse_dtype(std::string_view name) {
    struct Alias {
        std::string_view alias;
        DType type;
    };
    static constexpr std::array<Alias, 16> kAliases{{
        {"uint8", DType::u8},   {"uchar", DType::u8},    {"int8", DType::i8},
        {"char", DType::i8},    {"uint16", DType::u16},  {"ushort", DType::u16},
        {"int16", DType::i16},  {"short", DType::i16},   {"uint32", DType::u32},
        {"uint", DType::u32},   {"int32", DType::i32},   {"int", DType::i32},
        {"float", DType::f32},  {"float32", DType::f32}, {"double", DType::f64},
        {"float64", DType::f64},
    }};
    for (const auto& t : kTypes)
        if (t.name == name) return t.type;
    for (const auto& a : kAliases)
        if (a.alias == name) return a.type;
    throw InvalidArgument("unknown sample type '" + std::string(name) +
                          "' (expected one of u8, i8, u16, i16, u32, i32, f32, f64)");
}

}  // namespace tamr
