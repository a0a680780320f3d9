#include "tamr/codec/quantization_scheme.hpp"

#include <charconv>
#include <string>
#include <vector>

#include "tamr/core/error.hpp"

namespace tamr {

std::string QuantizationScheme::name() const {
    if (core == CoreQuantization::coded) return "coded";
    std::string u = factor_bits == 32 ? "U:32" : "U:" + std::to_string(factor_bits) + "lin";
    std::string b = "B:" + std::to_string(core_bits);
    switch (core) {
        case CoreQuantization::float32: b = "B:32"; break;
        case CoreQuantization::linear: b += "lin"; break;
        case CoreQuantization::log: b += "log"; break;
        case CoreQuantization::log_scaled: b += "logs"; break;
        case CoreQuantization::coded: break;
    }
    if (hot_corner && core != CoreQuantization::float32) b += "+";
    return u + " " + b;
}

namespace {

[[noreturn]] void bad(std::string_view text, const std::string& why) {
    throw InvalidArgument("quantization '" + std::string(text) + "': " + why +
                          " (expected e.g. 'U:16lin B:8log+', 'U:8lin B:8lin', 'U:32 B:32'; "
                          "U: 8lin 16lin 32; B: 8/12/16 with lin, log or logs, optional '+', or 32)");
}

}  // namespace

QuantizationScheme parse_quantization_scheme(std::string_view text) {
    QuantizationScheme s;
    bool seen_u = false, seen_b = false;
    std::size_t at = 0;
    while (at < text.size()) {
        while (at < text.size() && (text[at] == ' ' || text[at] == ',')) ++at;
        if (at >= text.size()) break;
        std::size_t end = at;
        while (end < text.size() && text[end] != ' ' && text[end] != ',') ++end;
        const std::string_view part = text.substr(at, end - at);
        at = end;
        if (part.size() < 3 || part[1] != ':' || (part[0] != 'U' && part[0] != 'B'))
            bad(text, "part '" + std::string(part) + "' is not U:... or B:...");
        const char which = part[0];
        std::string_view rest = part.substr(2);
        unsigned bits = 0;
        const auto [ptr, ec] = std::from_chars(rest.data(), rest.data() + rest.size(), bits);
        if (ec != std::errc()) bad(text, "part '" + std::string(part) + "' has no bit count");
        std::string_view kind = rest.substr(static_cast<std::size_t>(ptr - rest.data()));
        if (which == 'U') {
            if (seen_u) bad(text, "two U parts");
            seen_u = true;
            if (bits == 32 && (kind.empty() || kind == "f" || kind == "float")) {
                s.factor_bits = 32;
            } else if ((bits == 8 || bits == 16) && kind == "lin") {
                s.factor_bits = bits;
            } else {
                bad(text, "factor setting '" + std::string(part) + "' is not U:8lin, U:16lin or U:32");
            }
        } else {
            if (seen_b) bad(text, "two B parts");
            seen_b = true;
            bool plus = false;
            if (!kind.empty() && kind.back() == '+') {
                plus = true;
                kind.remove_suffix(1);
            }
            if (bits == 32 && (kind.empty() || kind == "f" || kind == "float")) {
                s.core = CoreQuantization::float32;
                s.core_bits = 32;
                s.hot_corner = false;
                if (plus) bad(text, "B:32 keeps every coefficient as float; '+' has no meaning there");
                continue;
            }
            if (bits != 8 && bits != 12 && bits != 16) bad(text, "core bits " + std::to_string(bits) + " not 8, 12, 16 or 32");
            if (kind == "lin")
                s.core = CoreQuantization::linear;
            else if (kind == "log")
                s.core = CoreQuantization::log;
            else if (kind == "logs")
                s.core = CoreQuantization::log_scaled;
            else
                bad(text, "core kind '" + std::string(kind) + "' is not lin, log or logs");
            s.core_bits = bits;
            s.hot_corner = plus;
        }
    }
    if (!seen_u && !seen_b) bad(text, "empty");
    return s;
}

}  // namespace tamr
