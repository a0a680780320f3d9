#pragma once
// Internal to module render: compiling and linking a compute shader, with the compiler's log
// in the error.
#include <epoxy/gl.h>

#include <algorithm>
#include <string>

#include "tamr/core/error.hpp"

namespace tamr::detail {

inline GLuint compile_compute(const std::string& source, const std::string& what) {
    const GLuint shader = glCreateShader(GL_COMPUTE_SHADER);
    const char* text = source.c_str();
    glShaderSource(shader, 1, &text, nullptr);
    glCompileShader(shader);
    GLint ok = 0;
    glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        char log[4096];
        glGetShaderInfoLog(shader, sizeof log, nullptr, log);
        glDeleteShader(shader);
        throw Error(what + ": the compute shader does not compile: " + log);
    }
    const GLuint program = glCreateProgram();
    glAttachShader(program, shader);
    glLinkProgram(program);
    glDeleteShader(shader);
    glGetProgramiv(program, GL_LINK_STATUS, &ok);
    if (!ok) {
        char log[4096];
        glGetProgramInfoLog(program, sizeof log, nullptr, log);
        glDeleteProgram(program);
        throw Error(what + ": the program does not link: " + log);
    }
    return program;
}

/// Grows a GL buffer to hold at least `bytes` (contents not kept).
inline void ensure_buffer(GLuint& buffer, std::size_t& capacity, std::size_t bytes) {
    if (buffer && capacity >= bytes) return;
    if (buffer) glDeleteBuffers(1, &buffer);
    glCreateBuffers(1, &buffer);
    capacity = std::max<std::size_t>(bytes, 256);
    glNamedBufferStorage(buffer, GLsizeiptr(capacity), nullptr, GL_DYNAMIC_STORAGE_BIT);
}

}  // namespace tamr::detail
