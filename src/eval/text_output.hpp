#pragma once
// Internal to module eval: what its SVG, CSV and Markdown writers share.
#include <filesystem>
#include <fstream>
#include <string>

#include "tamr/core/error.hpp"

namespace tamr::detail {

/// Text for an SVG/XML element: <, > and & escaped.
inline std::string xml_escape(const std::string& s) {
    std::string out;
    for (const char c : s) {
        if (c == '<') out += "&lt;";
        else if (c == '>') out += "&gt;";
        else if (c == '&') out += "&amp;";
        else out += c;
    }
    return out;
}

/// Writes `text` to <path>.partial and renames it: a reader never sees half a file.
inline void write_text_file(const std::filesystem::path& path, const std::string& text) {
    std::filesystem::path temporary = path;
    temporary += ".partial";
    {
        std::ofstream out(temporary, std::ios::trunc | std::ios::binary);
        out << text;
        if (!out) throw IoError("cannot write " + temporary.string());
    }
    std::filesystem::rename(temporary, path);
}

}  // namespace tamr::detail
