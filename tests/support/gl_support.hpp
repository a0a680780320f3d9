#pragma once
// GL for the render tests: one headless context per test binary (tests skip, with the reason,
// where none can be had, unless TAMR_REQUIRE_GL=1: then they fail, so CI cannot pass without
// running them) and image differences in 1/255 steps.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <optional>
#include <string>

#include "tamr/core/error.hpp"
#include "tamr/render/gl_context.hpp"
#include "tamr/render/render_types.hpp"

namespace tamr::test {

/// TAMR_REQUIRE_GL=1 (set by `make test` and .ci/run): a test that needs GL or Xvfb fails where
/// they are missing instead of skipping.
inline bool gl_required() {
    const char* v = std::getenv("TAMR_REQUIRE_GL");
    return v && std::string(v) == "1";
}

inline GlContext* gl_context() {
    static std::unique_ptr<GlContext> c;
    static std::optional<std::string> failure;
    if (!c && !failure) {
        try {
            c = GlContext::create_headless();
        } catch (const Error& e) {
            failure = e.what();
        }
    }
    return c.get();
}

#define REQUIRE_GL()                                                                               \
    if (!::tamr::test::gl_context()) {                                                             \
        if (::tamr::test::gl_required()) FAIL() << "TAMR_REQUIRE_GL=1 but no OpenGL 4.5 through EGL"; \
        GTEST_SKIP() << "no OpenGL 4.5 through EGL on this machine";                               \
    }

struct Difference {
    double mean = 0, worst = 0, share_above = 0;  // in 1/255 steps; share of channels > 8 steps off
};

inline Difference difference(const Image& a, const Image& b) {
    Difference d;
    std::size_t above = 0;
    for (std::size_t i = 0; i < a.rgba.size(); ++i) {
        const double e = std::abs(double(a.rgba[i]) - double(b.rgba[i]));
        d.mean += e;
        d.worst = std::max(d.worst, e);
        above += e > 8;
    }
    d.mean /= double(a.rgba.size());
    d.share_above = double(above) / double(a.rgba.size());
    return d;
}

}  // namespace tamr::test
