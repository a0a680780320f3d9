#include "tamr/render/gl_context.hpp"

#include <epoxy/egl.h>
#include <epoxy/gl.h>

#include <cstdio>
#include <cstdlib>

#include "tamr/core/error.hpp"

namespace tamr {

namespace {

std::string egl_error(const char* what) {
    char code[16];
    std::snprintf(code, sizeof code, "0x%04x", static_cast<unsigned>(eglGetError()));
    return std::string(what) + " (EGL error " + code + ")";
}

// A display without a window system: EGL_PLATFORM when the user set it; else the first EGL
// device (NVIDIA's headless path), then Mesa's surfaceless platform (llvmpipe), then the default.
EGLDisplay headless_display() {
    EGLint major = 0, minor = 0;
    const auto usable = [&](EGLDisplay d) { return d != EGL_NO_DISPLAY && eglInitialize(d, &major, &minor); };
    if (std::getenv("EGL_PLATFORM")) {
        const EGLDisplay d = eglGetDisplay(EGL_DEFAULT_DISPLAY);
        return usable(d) ? d : EGL_NO_DISPLAY;
    }
    if (epoxy_has_egl_extension(EGL_NO_DISPLAY, "EGL_EXT_platform_device") &&
        epoxy_has_egl_extension(EGL_NO_DISPLAY, "EGL_EXT_device_enumeration")) {
        EGLDeviceEXT devices[4];
        EGLint count = 0;
        if (eglQueryDevicesEXT(4, devices, &count) && count > 0) {
            const EGLDisplay d = eglGetPlatformDisplayEXT(EGL_PLATFORM_DEVICE_EXT, devices[0], nullptr);
            if (usable(d)) return d;
        }
    }
    if (epoxy_has_egl_extension(EGL_NO_DISPLAY, "EGL_MESA_platform_surfaceless")) {
        const EGLDisplay d = eglGetPlatformDisplayEXT(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
        if (usable(d)) return d;
    }
    const EGLDisplay d = eglGetDisplay(EGL_DEFAULT_DISPLAY);
    return usable(d) ? d : EGL_NO_DISPLAY;
}

}  // namespace

std::unique_ptr<GlContext> GlContext::create_headless() {
    std::unique_ptr<GlContext> c(new GlContext);
    EGLDisplay display = headless_display();
    if (display == EGL_NO_DISPLAY)
        throw Error(egl_error("no EGL display for headless OpenGL: install libegl-mesa0 and libgl1-mesa-dri (Mesa llvmpipe) "
                              "or an NVIDIA driver; EGL_PLATFORM, when set, must name a platform this machine has"));
    c->display_ = display;
    if (!eglBindAPI(EGL_OPENGL_API)) throw Error(egl_error("EGL cannot bind the OpenGL API"));
    const EGLint config_attributes[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
    EGLConfig config = nullptr;
    EGLint count = 0;
    eglChooseConfig(display, config_attributes, &config, 1, &count);
    const EGLint context_attributes[] = {EGL_CONTEXT_MAJOR_VERSION, 4, EGL_CONTEXT_MINOR_VERSION, 5,
                                         EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
    EGLContext context = eglCreateContext(display, count ? config : EGL_NO_CONFIG_KHR, EGL_NO_CONTEXT, context_attributes);
    if (context == EGL_NO_CONTEXT) throw Error(egl_error("no OpenGL 4.5 core context on this EGL display"));
    c->context_ = context;
    c->make_current();
    c->description_ = std::string(reinterpret_cast<const char*>(glGetString(GL_RENDERER))) + " | " +
                      reinterpret_cast<const char*>(glGetString(GL_VERSION));
    return c;
}

std::unique_ptr<GlContext> GlContext::adopt_current() {
    std::unique_ptr<GlContext> c(new GlContext);
    const GLubyte* renderer = glGetString(GL_RENDERER);
    if (!renderer) throw Error("no OpenGL context is current to adopt");
    GLint major = 0, minor = 0;
    glGetIntegerv(GL_MAJOR_VERSION, &major);
    glGetIntegerv(GL_MINOR_VERSION, &minor);
    c->description_ = std::string(reinterpret_cast<const char*>(renderer)) + " | " + reinterpret_cast<const char*>(glGetString(GL_VERSION));
    if (major * 10 + minor < 45) throw Error("OpenGL 4.5 is needed, this context has " + c->description_);
    return c;
}

void GlContext::make_current() {
    if (!display_) return;  // adopted: its owner keeps it current
    if (!eglMakeCurrent(static_cast<EGLDisplay>(display_), EGL_NO_SURFACE, EGL_NO_SURFACE, static_cast<EGLContext>(context_)))
        throw Error(egl_error("cannot make the OpenGL context current"));
}

GlContext::~GlContext() {
    if (context_) {
        eglMakeCurrent(static_cast<EGLDisplay>(display_), EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
        eglDestroyContext(static_cast<EGLDisplay>(display_), static_cast<EGLContext>(context_));
    }
    if (display_) eglTerminate(static_cast<EGLDisplay>(display_));
}

}  // namespace tamr
