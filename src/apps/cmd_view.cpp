// tamr view: the interactive viewer. A GLFW window whose OpenGL 4.5 context the out-of-core
// renderer (render/volume_renderer.hpp) draws into, and Dear ImGui panels over it. Thin: what
// the panels and the mouse change is render state (view/viewer_state.hpp), the same functions
// the scripted actions of --do call; frames never wait for bricks (the image refines as they
// stream in); screenshots and movies are converged frames, as `tamr render` makes them.

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <epoxy/gl.h>
// After epoxy: GLFW must not pull in a GL header of its own.
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
#include <imgui.h>
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl3.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>

#include "cli_common.hpp"
#include "commands.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/log.hpp"
#include "tamr/core/timer.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/render/gl_context.hpp"
#include "tamr/render/volume_renderer.hpp"
#include "tamr/store/container.hpp"
#include "tamr/view/viewer_state.hpp"

namespace tamr::cli {

namespace {

struct ViewOptions {
    std::string input;
    std::string size = "1280x800";
    std::string camera = "30,20,2.2", camera_file, camera_name;
    std::string tf = "grey";
    std::string mode = "dvr";
    double feature_scale = -1;
    std::size_t rank = 0;
    int level = -1;
    std::string gpu_budget = "1GiB";
    std::string screenshot;
    std::string screenshot_size;
    std::size_t frames = 0;
    std::string actions;
    std::string bookmarks = "tamr_view_bookmarks.json";
};

// The value histogram the transfer-function editor draws over: the coarsest level, 128 bins,
// log counts, normalized to the tallest.
std::vector<float> histogram(const ContainerReader& reader) {
    const std::size_t top = reader.octree().level_count() - 1;
    const Tensor<float> v = extract_region(reader, ExtractRequest{std::min<std::size_t>(top, 1), 0, {}});
    const auto& r = reader.header().range;
    std::vector<float> bins(128, 0.f);
    for (std::size_t i = 0; i < v.numel(); ++i) {
        const double t = r.max > r.min ? (v.data()[i] - r.min) / (r.max - r.min) : 0.0;
        bins[std::min<std::size_t>(127, std::size_t(std::clamp(t, 0.0, 1.0) * 127.999))] += 1;
    }
    float top_count = 0;
    for (float& b : bins) b = std::log1p(b), top_count = std::max(top_count, b);
    for (float& b : bins) b /= std::max(top_count, 1.f);
    return bins;
}

// The points the editor moves: the file's, or a preset sampled at 17 values.
std::vector<TfPoint> editable_points(const TransferFunctionFile& f) {
    if (f.preset.empty()) return f.points;
    const TransferFunction t = TransferFunction::preset(f.preset);
    std::vector<TfPoint> p;
    for (int i = 0; i <= 16; ++i) p.push_back({float(i) / 16.f, t.at(float(i) / 16.f)});
    return p;
}

class Viewer {
public:
    Viewer(const ViewOptions& o, std::shared_ptr<const ContainerReader> reader) : options_(o), reader_(std::move(reader)) {}

    int run() {
        const auto [w, h] = parse_image_size(options_.size, "--size");
        glfwSetErrorCallback([](int, const char* text) { log_debug(std::string("GLFW: ") + text); });
        if (!glfwInit())
            throw Error("tamr view needs a display: none could be opened (DISPLAY or WAYLAND_DISPLAY unset or unreachable); "
                        "run it under xvfb-run for scripts, or use tamr render for images without a window");
        glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 4);
        glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 5);
        glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
        glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
        window_ = glfwCreateWindow(int(w), int(h), ("tamr view: " + reader_->name()).c_str(), nullptr, nullptr);
        if (!window_) {
            glfwTerminate();
            throw Error("tamr view: this display offers no OpenGL 4.5 core context (a GPU driver or Mesa 20+ is needed)");
        }
        glfwMakeContextCurrent(window_);
        glfwSwapInterval(options_.screenshot.empty() ? 1 : 0);
        int result = 0;
        try {
            context_ = GlContext::adopt_current();
            setup();
            result = loop();
        } catch (...) {
            teardown();
            throw;
        }
        teardown();
        return result;
    }

private:
    void resize_cache(std::size_t bytes) {
        VolumeRendererOptions ro;
        ro.gpu_budget_bytes = bytes;
        ro.bricks_per_frame = 16;
        try {
            auto next = std::make_unique<VolumeRenderer>(*context_, reader_, ro);
            renderer_ = std::move(next);
            budget_mib_ = int(bytes >> 20);
            status_ = fmt::format("brick cache: {} slots", renderer_->slots());
        } catch (const Error& e) {
            if (!renderer_) throw;
            status_ = e.what();  // keep the cache there is
        }
    }

    void setup() {
        resize_cache(parse_bytes(options_.gpu_budget, "--gpu-budget"));
        // The initial state from the options, through the same actions a script uses.
        ViewerState& s = state_;
        if (!options_.camera_file.empty()) s.settings.camera = read_camera(options_.camera_file, options_.camera_name);
        else s.settings.camera = Camera::parse(options_.camera);
        s.home = s.settings.camera;
        s.tf.preset = "grey";
        apply_viewer_action(s, {"tf", options_.tf});
        apply_viewer_action(s, {"mode", options_.mode});
        s.lod.by = LodOptions::By::rank;
        s.lod.rank = options_.rank;
        if (options_.feature_scale >= 0) apply_viewer_action(s, {"feature-scale", std::to_string(options_.feature_scale)});
        if (options_.level >= 0) apply_viewer_action(s, {"level", std::to_string(options_.level)});
        if (std::filesystem::exists(options_.bookmarks)) s.bookmarks = read_cameras(options_.bookmarks);
        for (const ViewerAction& a : parse_viewer_actions(options_.actions)) script_.push_back(a);
        if (!options_.screenshot.empty()) {
            script_.push_back({"frames", std::to_string(std::max<std::size_t>(1, options_.frames))});
            script_.push_back({"screenshot", options_.screenshot});
            script_.push_back({"quit", ""});
        }
        histogram_ = histogram(*reader_);
        points_ = editable_points(s.tf);
        IMGUI_CHECKVERSION();
        ImGui::CreateContext();
        ImGui::GetIO().IniFilename = nullptr;
        ImGui::StyleColorsDark();
        ImGui_ImplGlfw_InitForOpenGL(window_, true);
        ImGui_ImplOpenGL3_Init("#version 450");
        imgui_ = true;
    }

    void teardown() {
        if (imgui_) {
            ImGui_ImplOpenGL3_Shutdown();
            ImGui_ImplGlfw_Shutdown();
            ImGui::DestroyContext();
            imgui_ = false;
        }
        if (slice_texture_) glDeleteTextures(1, &slice_texture_), slice_texture_ = 0;
        renderer_.reset();
        context_.reset();
        if (window_) glfwDestroyWindow(window_), window_ = nullptr;
        glfwTerminate();
    }

    // Script actions at frame boundaries; returns false to quit.
    bool run_script() {
        while (!script_.empty()) {
            if (wait_frames_ > 0) {
                --wait_frames_;
                return true;
            }
            const ViewerAction a = script_.front();
            script_.pop_front();
            if (a.key == "quit") return false;
            if (a.key == "frames") {
                wait_frames_ = std::size_t(std::max(0.0, std::stod(a.value.empty() ? "1" : a.value)));
                continue;
            }
            if (a.key == "screenshot") {
                screenshot(a.value.empty() ? next_screenshot_name() : a.value);
                continue;
            }
            if (a.key == "capture") {  // after this frame is drawn, panels and all
                capture_ = a.value.empty() ? next_screenshot_name() : a.value;
                return true;
            }
            apply_viewer_action(state_, a);
            if (a.key == "tf" || a.key == "opacity") points_ = editable_points(state_.tf);
        }
        return true;
    }

    std::string next_screenshot_name() {
        for (;; ++screenshot_count_) {
            const std::string name = fmt::format("tamr_view_{:04d}.png", screenshot_count_);
            if (!std::filesystem::exists(name)) return name;
        }
    }

    // A converged frame at the chosen (or window) size, with the overlay the view shows.
    void screenshot(const std::string& path) {
        RenderSettings s = state_.settings;
        if (!options_.screenshot_size.empty()) std::tie(s.width, s.height) = parse_image_size(options_.screenshot_size, "--screenshot-size");
        Image image = renderer_->render(s, state_.lod, true);
        if (state_.show_bricks) draw_brick_boxes(image, *reader_, renderer_->selection(), s);
        write_png(path, image);
        status_ = "saved " + path;
        std::printf("tamr view: %s (%zux%zu, %zu bricks)\n", path.c_str(), s.width, s.height, renderer_->selection().size());
    }

    void handle_mouse() {
        ImGuiIO& io = ImGui::GetIO();
        if (io.WantCaptureMouse) return;
        Camera& c = state_.settings.camera;
        if (ImGui::IsMouseDragging(ImGuiMouseButton_Left)) orbit(c, io.MouseDelta.x, io.MouseDelta.y);
        if (ImGui::IsMouseDragging(ImGuiMouseButton_Right) || ImGui::IsMouseDragging(ImGuiMouseButton_Middle))
            pan(c, io.MouseDelta.x, io.MouseDelta.y, double(state_.settings.height));
        if (io.MouseWheel != 0) zoom(c, io.MouseWheel);
    }

    void handle_keys() {
        ImGuiIO& io = ImGui::GetIO();
        if (io.WantCaptureKeyboard) return;
        Camera& c = state_.settings.camera;
        if (ImGui::IsKeyPressed(ImGui::GetKeyIndex(ImGuiKey_LeftArrow))) orbit(c, -20, 0);
        if (ImGui::IsKeyPressed(ImGui::GetKeyIndex(ImGuiKey_RightArrow))) orbit(c, 20, 0);
        if (ImGui::IsKeyPressed(ImGui::GetKeyIndex(ImGuiKey_UpArrow))) orbit(c, 0, 20);
        if (ImGui::IsKeyPressed(ImGui::GetKeyIndex(ImGuiKey_DownArrow))) orbit(c, 0, -20);
        const auto key = [&](int glfw_key) { return ImGui::IsKeyPressed(glfw_key); };
        if (key(GLFW_KEY_EQUAL) || key(GLFW_KEY_KP_ADD)) zoom(c, 1);
        if (key(GLFW_KEY_MINUS) || key(GLFW_KEY_KP_SUBTRACT)) zoom(c, -1);
        if (key(GLFW_KEY_R)) apply_viewer_action(state_, {"reset", ""});
        if (key(GLFW_KEY_P) || key(GLFW_KEY_F12)) screenshot(next_screenshot_name());
        if (key(GLFW_KEY_B)) apply_viewer_action(state_, {"bookmark", "view " + std::to_string(state_.bookmarks.size() + 1)});
        for (int n = 1; n <= 9; ++n)
            if (key(GLFW_KEY_0 + n) && std::size_t(n) <= state_.bookmarks.size()) c = state_.bookmarks[std::size_t(n) - 1].camera;
        if (key(GLFW_KEY_M)) {
            const RenderMode next = RenderMode((int(state_.settings.mode) + 1) % 4);
            apply_viewer_action(state_, {"mode", render_mode_name(next)});
        }
        if (key(GLFW_KEY_Q) || key(GLFW_KEY_ESCAPE)) glfwSetWindowShouldClose(window_, GLFW_TRUE);
    }

    void panel_view() {
        ImGui::SetNextWindowPos(ImVec2(10, 10), ImGuiCond_FirstUseEver);
        ImGui::SetNextWindowSize(ImVec2(330, 0), ImGuiCond_FirstUseEver);
        ImGui::Begin("View");
        ViewerState& s = state_;
        const char* modes[] = {"dvr", "mip", "iso", "normals"};
        int mode = int(s.settings.mode);
        if (ImGui::Combo("mode", &mode, modes, 4)) s.settings.mode = RenderMode(mode);
        ImGui::SameLine();
        ImGui::Checkbox("bricks", &s.show_bricks);
        if (s.settings.mode == RenderMode::dvr) ImGui::Checkbox("shading", &s.settings.shading);
        if (s.settings.mode == RenderMode::iso || s.settings.mode == RenderMode::normals) ImGui::SliderFloat("iso value", &s.settings.iso, 0, 1);
        ImGui::Separator();
        // The thesis's two controls: one rank for every brick, or a feature scale that chooses
        // level and rank per brick from the stored LOD errors (model 2).
        const bool has_errors = !reader_->header().lod_ranks.empty();
        int by = s.lod.by == LodOptions::By::feature_scale ? 1 : s.lod.by == LodOptions::By::level ? 2 : 0;
        ImGui::RadioButton("rank", &by, 0);
        ImGui::SameLine();
        if (has_errors) ImGui::RadioButton("feature scale", &by, 1), ImGui::SameLine();
        ImGui::RadioButton("level", &by, 2);
        s.lod.by = by == 1 ? LodOptions::By::feature_scale : by == 2 ? LodOptions::By::level : LodOptions::By::rank;
        int rank = int(s.lod.rank ? s.lod.rank : reader_->header().rank);
        if (s.lod.by != LodOptions::By::feature_scale && ImGui::SliderInt("K", &rank, 1, int(reader_->header().rank)))
            s.lod.rank = std::size_t(rank);
        if (s.lod.by == LodOptions::By::feature_scale) {
            const auto& r = reader_->header().range;
            float e = float(s.lod.feature_scale);
            if (ImGui::SliderFloat("epsilon", &e, 0, float(0.1 * (r.max - r.min)), "%.4g", ImGuiSliderFlags_Logarithmic))
                s.lod.feature_scale = e;
        }
        if (s.lod.by == LodOptions::By::level) {
            int level = int(s.lod.level);
            if (ImGui::SliderInt("level##fixed", &level, 0, int(reader_->octree().level_count() - 1))) s.lod.level = std::size_t(level);
        } else {
            // The level bias: how many voxels a pixel may hold before a brick is refined.
            float ppv = float(s.lod.pixels_per_voxel);
            if (ImGui::SliderFloat("level bias", &ppv, 0.25f, 8, "%.2f px/voxel", ImGuiSliderFlags_Logarithmic)) s.lod.pixels_per_voxel = ppv;
        }
        // The GPU memory budget: a new brick cache of that size (its bricks load again).
        ImGui::SliderInt("GPU MiB", &budget_mib_, 16, 16384, "%d", ImGuiSliderFlags_Logarithmic);
        ImGui::SameLine();
        if (ImGui::Button("apply")) resize_cache(std::size_t(budget_mib_) << 20);
        ImGui::Separator();
        ImGui::SliderFloat3("clip min", s.settings.clip_box.data(), 0, 1);
        ImGui::SliderFloat3("clip max", s.settings.clip_box.data() + 3, 0, 1);
        for (int n = 0; n < 3; ++n) s.settings.clip_box[std::size_t(n) + 3] = std::max(s.settings.clip_box[std::size_t(n) + 3], s.settings.clip_box[std::size_t(n)]);
        ImGui::SliderFloat3("plane normal", s.settings.clip_plane.data(), -1, 1);
        ImGui::SliderFloat("plane offset", &s.settings.clip_plane[3], -1.5f, 1.5f);
        if (ImGui::Button("no clipping")) s.settings.clip_box = {0, 0, 0, 1, 1, 1}, s.settings.clip_plane = {0, 0, 0, 0};
        ImGui::Separator();
        Camera& c = s.settings.camera;
        ImGui::Text("camera az %.1f el %.1f dist %.2f", c.azimuth_deg, c.elevation_deg, c.distance);
        if (ImGui::Button("reset view (R)")) c = s.home;
        ImGui::SameLine();
        if (ImGui::Button("bookmark (B)")) apply_viewer_action(s, {"bookmark", "view " + std::to_string(s.bookmarks.size() + 1)});
        for (std::size_t i = 0; i < s.bookmarks.size(); ++i) {
            if (ImGui::Button(fmt::format("{}##b{}", s.bookmarks[i].name, i).c_str())) c = s.bookmarks[i].camera;
            if (i % 4 != 3 && i + 1 < s.bookmarks.size()) ImGui::SameLine();
        }
        if (!s.bookmarks.empty() && ImGui::Button("save bookmarks")) {
            write_cameras(options_.bookmarks, s.bookmarks);
            status_ = "bookmarks saved to " + options_.bookmarks + " (tamr render --camera-file)";
        }
        ImGui::Separator();
        if (ImGui::Button("screenshot (P)")) screenshot(next_screenshot_name());
        ImGui::SameLine();
        if (movie_frame_ < 0 && ImGui::Button(s.bookmarks.size() >= 2 ? "movie through bookmarks" : "movie: orbit")) movie_frame_ = 0;
        ImGui::Checkbox("slice view", &s.show_slice);
        if (!status_.empty()) ImGui::TextWrapped("%s", status_.c_str());
        ImGui::End();
    }

    // Control points over the histogram: drag to move (value, opacity), click to add, right
    // click to remove; the selected point's colour below.
    void panel_transfer_function() {
        ImGui::SetNextWindowPos(ImVec2(float(state_.settings.width) - 10, float(state_.settings.height) - 10), ImGuiCond_FirstUseEver,
                                ImVec2(1, 1));
        ImGui::SetNextWindowSize(ImVec2(330, 0), ImGuiCond_FirstUseEver);
        ImGui::Begin("Transfer function");
        const char* presets[] = {"grey", "bone", "hot"};
        int preset = -1;
        for (int i = 0; i < 3; ++i)
            if (state_.tf.preset == presets[i]) preset = i;
        if (ImGui::Combo("preset", &preset, presets, 3)) {
            apply_viewer_action(state_, {"tf", presets[preset]});
            points_ = editable_points(state_.tf);
        }
        if (ImGui::SliderFloat("opacity", &state_.tf.opacity_scale, 0, 4)) state_.update_tf();
        const ImVec2 origin = ImGui::GetCursorScreenPos();
        const ImVec2 size(std::max(ImGui::GetContentRegionAvail().x, 100.f), 120.f);
        ImDrawList* draw = ImGui::GetWindowDrawList();
        draw->AddRectFilled(origin, ImVec2(origin.x + size.x, origin.y + size.y), IM_COL32(30, 30, 30, 255));
        for (std::size_t b = 0; b < histogram_.size(); ++b) {
            const float x0 = origin.x + size.x * float(b) / float(histogram_.size()), x1 = origin.x + size.x * float(b + 1) / float(histogram_.size());
            draw->AddRectFilled(ImVec2(x0, origin.y + size.y * (1 - histogram_[b])), ImVec2(x1, origin.y + size.y), IM_COL32(80, 80, 90, 255));
        }
        ImGui::InvisibleButton("tf canvas", size, ImGuiButtonFlags_MouseButtonLeft | ImGuiButtonFlags_MouseButtonRight);
        const ImVec2 mouse = ImGui::GetIO().MousePos;
        const auto to_point = [&](ImVec2 m) {
            return std::array<float, 2>{std::clamp((m.x - origin.x) / size.x, 0.f, 1.f), std::clamp(1 - (m.y - origin.y) / size.y, 0.f, 1.f)};
        };
        const auto near_point = [&]() -> int {
            for (std::size_t i = 0; i < points_.size(); ++i) {
                const float px = origin.x + points_[i].value * size.x, py = origin.y + (1 - points_[i].rgba[3]) * size.y;
                if (std::hypot(px - mouse.x, py - mouse.y) < 7) return int(i);
            }
            return -1;
        };
        bool changed = false;
        if (ImGui::IsItemActivated() && ImGui::IsMouseClicked(ImGuiMouseButton_Left)) {
            dragged_ = near_point();
            if (dragged_ < 0) {  // a new point, coloured as the function is there
                const auto p = to_point(mouse);
                auto rgba = state_.settings.tf.at(p[0]);
                rgba[3] = p[1];
                const auto at = std::upper_bound(points_.begin(), points_.end(), p[0], [](float v, const TfPoint& q) { return v < q.value; });
                dragged_ = int(points_.insert(at, TfPoint{p[0], rgba}) - points_.begin());
                changed = true;
            }
            selected_ = dragged_;
        }
        if (ImGui::IsItemActive() && dragged_ >= 0 && ImGui::IsMouseDragging(ImGuiMouseButton_Left)) {
            const auto p = to_point(mouse);
            const std::size_t i = std::size_t(dragged_);
            const float lo = i > 0 ? points_[i - 1].value : 0.f, hi = i + 1 < points_.size() ? points_[i + 1].value : 1.f;
            points_[i].value = std::clamp(p[0], lo, hi);
            points_[i].rgba[3] = p[1];
            changed = true;
        }
        if (!ImGui::IsItemActive()) dragged_ = -1;
        if (ImGui::IsItemHovered() && ImGui::IsMouseClicked(ImGuiMouseButton_Right) && points_.size() > 2) {
            if (const int i = near_point(); i >= 0) points_.erase(points_.begin() + i), selected_ = -1, changed = true;
        }
        for (std::size_t i = 0; i < points_.size(); ++i) {
            const ImVec2 p(origin.x + points_[i].value * size.x, origin.y + (1 - points_[i].rgba[3]) * size.y);
            if (i > 0)
                draw->AddLine(ImVec2(origin.x + points_[i - 1].value * size.x, origin.y + (1 - points_[i - 1].rgba[3]) * size.y), p,
                              IM_COL32(220, 220, 220, 255));
            const auto& c = points_[i].rgba;
            draw->AddCircleFilled(p, 5, IM_COL32(int(c[0] * 255), int(c[1] * 255), int(c[2] * 255), 255));
            draw->AddCircle(p, 5, int(i) == selected_ ? IM_COL32(255, 255, 0, 255) : IM_COL32(255, 255, 255, 255));
        }
        if (selected_ >= 0 && std::size_t(selected_) < points_.size())
            changed |= ImGui::ColorEdit3("colour", points_[std::size_t(selected_)].rgba.data());
        if (changed) {
            state_.tf.preset.clear();
            state_.tf.points = points_;
            state_.update_tf();
        }
        ImGui::InputText("file", tf_path_, sizeof tf_path_);
        if (ImGui::Button("save")) {
            write_transfer_function(tf_path_, state_.tf);
            status_ = std::string("saved ") + tf_path_ + " (tamr render --tf)";
        }
        ImGui::SameLine();
        if (ImGui::Button("load")) {
            try {
                apply_viewer_action(state_, {"tf", tf_path_});
                points_ = editable_points(state_.tf);
            } catch (const Error& e) {
                status_ = e.what();
            }
        }
        ImGui::End();
    }

    void panel_statistics(double fps) {
        const FrameStats& st = renderer_->stats();
        ImGui::SetNextWindowPos(ImVec2(float(state_.settings.width) - 10, 10), ImGuiCond_Always, ImVec2(1, 0));
        ImGui::SetNextWindowBgAlpha(0.6f);
        ImGui::Begin("Statistics", nullptr,
                     ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoFocusOnAppearing);
        ImGui::Text("%.1f fps  %s", fps, context_->description().substr(0, 28).c_str());
        ImGui::Text("select %.1f  decode %.1f  upload %.1f  ray cast %.1f ms", st.select_ms, st.decode_ms, st.upload_ms, st.render_ms);
        ImGui::Text("bricks: %zu wanted, %zu rendered, %zu decoded", st.wanted, st.rendered, st.decoded);
        ImGui::Text("cache: %zu of %zu slots (%.0f MiB)", st.cache_used, st.cache_slots, double(st.cache_bytes) / double(1 << 20));
        if (st.missing > 0) ImGui::TextColored(ImVec4(1, 0.8f, 0.2f, 1), "loading %zu bricks...", st.missing);
        ImGui::End();
    }

    // A section through the volume at a level, through the transfer function.
    void panel_slice() {
        if (!state_.show_slice) return;
        ImGui::SetNextWindowPos(ImVec2(10, float(state_.settings.height) - 10), ImGuiCond_FirstUseEver, ImVec2(0, 1));
        ImGui::SetNextWindowSize(ImVec2(260, 300), ImGuiCond_FirstUseEver);
        ImGui::Begin("Slice", &state_.show_slice);
        const char* axes[] = {"x", "y", "z"};
        bool changed = ImGui::Combo("axis", &state_.slice_axis, axes, 3);
        changed |= ImGui::SliderFloat("at", &state_.slice_at, 0, 1);
        changed |= ImGui::SliderInt("level", &state_.slice_level, 0, int(reader_->octree().level_count() - 1));
        if (changed || !slice_texture_ || slice_tf_ != state_.settings.tf.table) update_slice();
        const float avail = ImGui::GetContentRegionAvail().x;
        ImGui::Image(reinterpret_cast<ImTextureID>(std::intptr_t(slice_texture_)), ImVec2(avail, avail * float(slice_h_) / float(std::max<std::size_t>(slice_w_, 1))));
        ImGui::End();
    }

    void update_slice() {
        const std::size_t axis = std::size_t(state_.slice_axis), level = std::size_t(state_.slice_level);
        const Dims3& d = reader_->octree().level_dims(level);
        Box box{{0, 0, 0}, d};
        const std::size_t index = std::min(d[axis] - 1, std::size_t(std::lround(state_.slice_at * float(d[axis] - 1))));
        box.begin[axis] = index, box.end[axis] = index + 1;
        Tensor<float> v = extract_region(*reader_, ExtractRequest{level, state_.lod.rank, box}, &slice_cache_);
        const auto& r = reader_->header().range;
        for (std::size_t i = 0; i < v.numel(); ++i) v.data()[i] = float((v.data()[i] - r.min) / std::max(r.max - r.min, 1e-30));
        const Image image = slice_image(v.data(), {v.dim(0), v.dim(1), v.dim(2)}, axis, 0, state_.settings.tf);
        slice_w_ = image.width, slice_h_ = image.height;
        const std::vector<std::uint8_t>& rgba = image.rgba;
        if (slice_texture_) glDeleteTextures(1, &slice_texture_);
        glCreateTextures(GL_TEXTURE_2D, 1, &slice_texture_);
        glTextureStorage2D(slice_texture_, 1, GL_RGBA8, GLsizei(slice_w_), GLsizei(slice_h_));
        glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
        glTextureSubImage2D(slice_texture_, 0, 0, 0, GLsizei(slice_w_), GLsizei(slice_h_), GL_RGBA, GL_UNSIGNED_BYTE, rgba.data());
        glTextureParameteri(slice_texture_, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
        glTextureParameteri(slice_texture_, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
        slice_tf_ = state_.settings.tf.table;
    }

    // One converged movie frame per loop iteration (the interface stays live): through the
    // bookmarks as keyframes when there are two or more, else a full orbit; 72 frames.
    void movie_step() {
        if (movie_frame_ < 0) return;
        constexpr int kFrames = 72;
        CameraPath path;
        if (state_.bookmarks.size() >= 2) {
            for (std::size_t i = 0; i < state_.bookmarks.size(); ++i) path.times.push_back(double(i)), path.cameras.push_back(state_.bookmarks[i].camera);
        } else {
            Camera end = state_.settings.camera;
            end.azimuth_deg += 360;
            path.times = {0, 1};
            path.cameras = {state_.settings.camera, end};
        }
        const std::string dir = "tamr_view_movie";
        std::filesystem::create_directories(dir);
        if (movie_frame_ == 0) write_camera_path(dir + "/path.json", path);
        RenderSettings s = state_.settings;
        s.camera = path.frame(std::size_t(movie_frame_), kFrames);
        Image image = renderer_->render(s, state_.lod, true);
        if (state_.show_bricks) draw_brick_boxes(image, *reader_, renderer_->selection(), s);
        write_png(fmt::format("{}/frame_{:04d}.png", dir, movie_frame_), image);
        status_ = fmt::format("movie: frame {} of {} in {}/", movie_frame_ + 1, kFrames, dir);
        if (++movie_frame_ == kFrames) movie_frame_ = -1, status_ += " done (path.json: tamr render --path)";
    }

    int loop() {
        Stopwatch clock;
        double fps = 0;
        while (!glfwWindowShouldClose(window_)) {
            glfwPollEvents();
            int fw = 0, fh = 0;
            glfwGetFramebufferSize(window_, &fw, &fh);
            if (fw < 1 || fh < 1) continue;  // minimized
            state_.settings.width = std::size_t(fw), state_.settings.height = std::size_t(fh);
            try {
                if (!run_script()) break;
                ImGui_ImplOpenGL3_NewFrame();
                ImGui_ImplGlfw_NewFrame();
                ImGui::NewFrame();
                handle_mouse();
                handle_keys();
                panel_view();
                panel_transfer_function();
                panel_slice();
                movie_step();
                // The frame does not wait for bricks: what is loading shows coarser until it arrives.
                const unsigned texture = renderer_->render_to_texture(state_.settings, state_.lod, false);
                panel_statistics(fps);
                ImGui::GetBackgroundDrawList()->AddImage(reinterpret_cast<ImTextureID>(std::intptr_t(texture)), ImVec2(0, 0),
                                                         ImVec2(float(fw), float(fh)));
                if (state_.show_bricks) draw_bricks_overlay();
            } catch (const InvalidArgument& e) {
                if (!options_.screenshot.empty() || !options_.actions.empty()) throw;  // a script's mistake ends the run
                status_ = e.what();
                ImGui::EndFrame();
                continue;
            }
            ImGui::Render();
            glBindFramebuffer(GL_FRAMEBUFFER, 0);
            glViewport(0, 0, fw, fh);
            glClearColor(0, 0, 0, 1);
            glClear(GL_COLOR_BUFFER_BIT);
            ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
            if (!capture_.empty()) capture_window(fw, fh);
            glfwSwapBuffers(window_);
            const double dt = clock.seconds();
            clock.restart();
            fps = dt > 0 ? 0.9 * fps + 0.1 / dt : fps;
        }
        if (!state_.bookmarks.empty() && options_.screenshot.empty()) write_cameras(options_.bookmarks, state_.bookmarks);
        return 0;
    }

    // The window as drawn (the back buffer before the swap), rows flipped to the top first.
    void capture_window(int fw, int fh) {
        Image image{std::size_t(fw), std::size_t(fh), std::vector<std::uint8_t>(4 * std::size_t(fw) * std::size_t(fh))};
        glPixelStorei(GL_PACK_ALIGNMENT, 1);
        glReadPixels(0, 0, fw, fh, GL_RGBA, GL_UNSIGNED_BYTE, image.rgba.data());
        const std::size_t row = 4 * std::size_t(fw);
        for (std::size_t y = 0; y < std::size_t(fh) / 2; ++y)
            std::swap_ranges(image.rgba.begin() + std::ptrdiff_t(y * row), image.rgba.begin() + std::ptrdiff_t((y + 1) * row),
                             image.rgba.begin() + std::ptrdiff_t((std::size_t(fh) - 1 - y) * row));
        write_png(capture_, image);
        std::printf("tamr view: %s (the window, %dx%d)\n", capture_.c_str(), fw, fh);
        capture_.clear();
    }

    // The brick boxes over the view, as draw_brick_boxes draws them into screenshots.
    void draw_bricks_overlay() {
        ImDrawList* draw = ImGui::GetBackgroundDrawList();
        for (const ScreenLine& l : brick_box_lines(*reader_, renderer_->selection(), state_.settings))
            draw->AddLine(ImVec2(l.a[0], l.a[1]), ImVec2(l.b[0], l.b[1]),
                          IM_COL32(int(l.rgb[0] * 255), int(l.rgb[1] * 255), int(l.rgb[2] * 255), 255));
    }

    ViewOptions options_;
    std::shared_ptr<const ContainerReader> reader_;
    GLFWwindow* window_ = nullptr;
    std::unique_ptr<GlContext> context_;
    std::unique_ptr<VolumeRenderer> renderer_;
    bool imgui_ = false;
    ViewerState state_;
    std::deque<ViewerAction> script_;
    std::size_t wait_frames_ = 0;
    std::vector<float> histogram_;
    std::vector<TfPoint> points_;
    int dragged_ = -1, selected_ = -1;
    char tf_path_[512] = "tf.json";
    std::string status_;
    std::string capture_;
    int screenshot_count_ = 0;
    int budget_mib_ = 1024;
    int movie_frame_ = -1;
    unsigned slice_texture_ = 0;
    std::size_t slice_w_ = 0, slice_h_ = 0;
    std::vector<std::array<float, 4>> slice_tf_;
    DecodedBrickCache slice_cache_{std::size_t{256} << 20};
};

void run_view(const ViewOptions& o) {
    // The file first: a clear message before any window opens.
    if (!std::filesystem::exists(o.input)) throw NotFound("cannot open " + o.input + ": no such file");
    if (!is_container(o.input))
        throw InvalidArgument(o.input + " is not a .tamr container: compress it first (tamr compress " + o.input + " -o volume.tamr)");
    (void)parse_viewer_actions(o.actions);  // a mistyped script fails before the window
    if (!o.screenshot.empty()) refuse_output_over_input(o.screenshot, {o.input, o.bookmarks, o.tf, o.camera_file});
    refuse_output_over_input(o.bookmarks, {o.input, o.tf, o.camera_file});
    auto reader = ContainerReader::open(o.input);
    Viewer viewer(o, reader);
    viewer.run();
}

}  // namespace

void add_view_command(CLI::App& app) {
    auto o = std::make_shared<ViewOptions>();
    CLI::App* cmd = app.add_subcommand("view",
                                       "Explore a .tamr interactively: orbit (left drag), pan (right drag), zoom (wheel); rank and "
                                       "feature-scale sliders, transfer-function editor, clipping, slice view, screenshots (P)");
    cmd->add_option("input", o->input, ".tamr container")->required();
    cmd->add_option("--size", o->size, "Window WIDTHxHEIGHT")->capture_default_str();
    cmd->add_option("--camera", o->camera, "Start camera az,el,dist")->capture_default_str();
    cmd->add_option("--camera-file", o->camera_file, "Start camera from a JSON file (bookmarks)");
    cmd->add_option("--camera-name", o->camera_name, "With --camera-file: the bookmark of this name");
    cmd->add_option("--tf", o->tf, "Transfer function: grey, bone, hot or a .json file")->capture_default_str();
    cmd->add_option("--mode", o->mode, "dvr, mip, iso, normals or bricks")->capture_default_str();
    cmd->add_option("--feature-scale", o->feature_scale, "Start with this feature scale (model 2)");
    cmd->add_option("--rank", o->rank, "Start with every brick at rank K");
    cmd->add_option("--level", o->level, "Start with every brick of this level");
    cmd->add_option("--gpu-budget", o->gpu_budget, "GPU memory for the brick cache")->capture_default_str();
    cmd->add_option("--bookmarks", o->bookmarks, "Bookmark file: read at start, written on exit and by 'save bookmarks'")
        ->capture_default_str();
    cmd->add_option("--do", o->actions,
                    "Scripted actions, ';'-separated, run in order at frame boundaries: rank=K, feature-scale=E, level=L, "
                    "tf=NAME|FILE.json, opacity=S, mode=M, iso=V, camera=az,el,dist, orbit=dx,dy, pan=dx,dy, zoom=steps, "
                    "clip=..., clip-plane=...|off, bookmark=NAME, restore=NAME, reset, slice=x|y|z|off, slice-at=V, frames=N, "
                    "screenshot=PATH (the view, converged), capture=PATH (the window with its panels), quit");
    cmd->add_option("--screenshot", o->screenshot, "Render --frames frames, save the last (converged) as this PNG and exit");
    cmd->add_option("--screenshot-size", o->screenshot_size, "Screenshots at WIDTHxHEIGHT instead of the window's size");
    cmd->add_option("--frames", o->frames, "With --screenshot: frames to run first")->capture_default_str();
    cmd->callback([o] { run_view(*o); });
}

}  // namespace tamr::cli
