#pragma once
// An OpenGL 4.5 core context without a window, through EGL (libepoxy): NVIDIA's driver, or
// Mesa's llvmpipe on CPU with EGL_PLATFORM=surfaceless (how CI renders); or the context of a
// window (tamr view's GLFW window), adopted. The renderers work in either.
#include <memory>
#include <string>

namespace tamr {

class GlContext {
public:
    /// Creates and makes current a headless context. Throws Error naming what is missing (no
    /// EGL display, no OpenGL 4.5 core context) when the machine has no usable GL.
    static std::unique_ptr<GlContext> create_headless();
    /// The context current on this thread, made by someone else (a GLFW window): not owned,
    /// make_current() leaves it to its owner. Throws Error when none is current or it is
    /// older than OpenGL 4.5.
    static std::unique_ptr<GlContext> adopt_current();
    ~GlContext();
    GlContext(const GlContext&) = delete;
    GlContext& operator=(const GlContext&) = delete;
    /// GL_RENDERER and GL_VERSION, e.g. "llvmpipe (LLVM 15.0.6, 256 bits) | 4.5 (Core Profile) Mesa 22.3.6".
    const std::string& description() const { return description_; }
    void make_current();

private:
    GlContext() = default;
    void* display_ = nullptr;
    void* context_ = nullptr;
    std::string description_;
};

}  // namespace tamr
