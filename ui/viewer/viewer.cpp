// `mvr view`: GLFW window + VTK (vtkMvrSubspaceMapper) + Dear ImGui, after the recipe of
// shared/PLATFORM.md. The panels edit a ViewModel (view_model.h); VtkScene (scene_bridge.h)
// hands its volumes to the mapper. Nothing here throws past cmd_view.
#include <vtk_glew.h>  // before any other GL header
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl3.h>
#include <imgui.h>
#include <imgui_stdlib.h>
#include <vtkCamera.h>
#include <vtkGenericOpenGLRenderWindow.h>
#include <vtkImageData.h>
#include <vtkMultiVolume.h>
#include <vtkNew.h>
#include <vtkObjectFactory.h>
#include <vtkOpenGLState.h>
#include <vtkOutputWindow.h>
#include <vtkRenderer.h>
#include <vtkSmartPointer.h>
#include <vtkVolume.h>

#include <algorithm>
#include <array>
#include <cfloat>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <numeric>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "plugin/base/numbers.h"
#include "plugin/base/error.h"
#include "plugin/base/json.h"
#include "plugin/vtk/gl/gl_info.h"
#include "plugin/vtk/vtkMvrSubspaceMapper.h"
#include "plugin/vtk/vtk_convert.h"
#include "transfer_functions/presets.h"
#include "transfer_functions/tf_io.h"
#include "ui/scene/embedded.h"
#include "ui/scene/png.h"
#include "ui/viewer/replay.h"
#include "ui/viewer/scene_bridge.h"
#include "ui/viewer/video.h"
#include "ui/viewer/view_model.h"
#include "ui/viewer/viewer.h"

namespace fs = std::filesystem;

namespace mvr::viewer {

namespace {

const char* kViewUsage =
    "usage: mvr view [SCENE] [--size WxH] [--backend cpu|gl|auto] [--no-ui]\n"
    "                [--replay FILE] [--record FILE] [--frames N] [--screenshot PATH] [--force]\n"
    "                [--save-on-exit FILE] [--turntable FILE.avi [--turntable-frames N]]\n"
    "                [--coarse F] [--bench [--out FILE]]\n"
    "SCENE: a scene config or \"default\" (the embedded phantom; also without SCENE).\n"
    "Keys: 1-6 anterior/posterior/left/right/superior/inferior view, r reset camera,\n"
    "      h hide/show panels, F1-F9 show/hide tissue 1-9, ctrl+z / ctrl+y undo/redo the\n"
    "      last edit (panels or transfer functions), q quit. Mouse: left drag rotate,\n"
    "      shift+left or middle drag pan, right drag or wheel zoom, ctrl+left spin.\n"
    "      See docs/viewer.md.\n";

struct Options {
    std::string scene = "default";
    std::string backend;  // "" : the scene's
    int width = 1100, height = 760;
    std::string replay, record, screenshot, bench_out, save_on_exit, turntable;
    int turntable_frames = 72;
    int frames = -1;  // exit after this many frames (and a full-quality one)
    bool force = false, no_ui = false, bench = false;
    int coarse = 0;  // image size divisor while dragging (1: none; 0: auto, from the frame time)
};

int to_int(const std::string& s, const std::string& what) {
    char* end = nullptr;
    long v = std::strtol(s.c_str(), &end, 10);
    if (s.empty() || *end) fail(what + " must be an integer, got \"" + s + "\"");
    return static_cast<int>(v);
}

Options parse_options(int argc, char** argv) {
    Options o;
    bool scene_given = false;
    for (int i = 2; i < argc; ++i) {
        std::string a = argv[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= argc) fail(a + " needs a value");
            return argv[++i];
        };
        if (a == "--size") {
            std::string v = value();
            int w = 0, h = 0;
            if (std::sscanf(v.c_str(), "%dx%d", &w, &h) != 2 || w < 64 || h < 64 || w > 8192 ||
                h > 8192)
                fail("--size must be WxH with 64..8192, got \"" + v + "\"");
            o.width = w, o.height = h;
        } else if (a == "--backend") {
            o.backend = value();
            if (o.backend != "cpu" && o.backend != "gl" && o.backend != "auto")
                fail("--backend must be cpu, gl or auto, got \"" + o.backend + "\"");
        } else if (a == "--replay") {
            o.replay = value();
        } else if (a == "--record") {
            o.record = value();
        } else if (a == "--screenshot") {
            o.screenshot = value();
        } else if (a == "--turntable") {
            o.turntable = value();
        } else if (a == "--turntable-frames") {
            o.turntable_frames = to_int(value(), "--turntable-frames");
            if (o.turntable_frames < 2 || o.turntable_frames > 3600)
                fail("--turntable-frames must be 2..3600");
        } else if (a == "--save-on-exit") {
            o.save_on_exit = value();
        } else if (a == "--out") {
            o.bench_out = value();
        } else if (a == "--frames") {
            o.frames = to_int(value(), "--frames");
            if (o.frames < 1) fail("--frames must be at least 1");
        } else if (a == "--coarse") {
            o.coarse = to_int(value(), "--coarse");
            if (o.coarse < 0 || o.coarse > 8) fail("--coarse must be 0 (auto) .. 8");
        } else if (a == "--force") {
            o.force = true;
        } else if (a == "--no-ui") {
            o.no_ui = true;
        } else if (a == "--bench") {
            o.bench = true;
        } else if (a == "--help" || a == "-h") {
            std::fputs(kViewUsage, stdout);
            std::exit(0);
        } else if (a.size() > 1 && a[0] == '-') {
            fail("unknown option " + a + "\n" + kViewUsage);
        } else {
            if (scene_given) fail("mvr view takes one SCENE");
            o.scene = a;
            scene_given = true;
        }
    }
    for (const std::string* p :
         {&o.screenshot, &o.record, &o.bench_out, &o.save_on_exit, &o.turntable})
        if (!p->empty() && fs::exists(*p) && !o.force)
            fail(*p + ": exists; not overwriting it (use --force)");
    return o;
}

// VTK reports shader errors only in its log: keep them for the window and stderr.
class ViewerOutput : public vtkOutputWindow {
  public:
    static ViewerOutput* New();
    vtkTypeMacro(ViewerOutput, vtkOutputWindow);
    void DisplayErrorText(const char* t) override {
        std::fprintf(stderr, "mvr view: VTK error: %s\n", t);
        if (errors.size() < 8) errors.push_back(t);
    }
    void DisplayWarningText(const char* t) override {
        std::fprintf(stderr, "mvr view: VTK: %s\n", t);
    }
    void DisplayGenericWarningText(const char* t) override { DisplayWarningText(t); }
    void DisplayText(const char* t) override { std::fprintf(stderr, "%s", t); }
    std::vector<std::string> errors;
};
vtkStandardNewMacro(ViewerOutput);

// Built-in transfer functions: mvr's own (mvr-*) and the published presets.
std::vector<std::string> all_presets() {
    std::vector<std::string> out;
    for (const auto& b : kBuiltinTfs) out.push_back(b.name);
    for (const auto& n : preset_names()) out.push_back(n);
    return out;
}

TransferFunction named_preset(const std::string& name) {
    for (const auto& b : kBuiltinTfs)
        if (name == b.name) return transfer_function_from_json(json::parse(b.json, b.name), b.name);
    return preset(name);
}

int key_from_name(const std::string& n) {
    if (n.size() == 1 && n[0] >= 'a' && n[0] <= 'z') return GLFW_KEY_A + (n[0] - 'a');
    if (n.size() == 1 && n[0] >= '0' && n[0] <= '9') return GLFW_KEY_0 + (n[0] - '0');
    if (n.size() >= 2 && n[0] == 'f') {
        int k = std::atoi(n.c_str() + 1);
        if (k >= 1 && k <= 12) return GLFW_KEY_F1 + k - 1;
    }
    if (n == "escape") return GLFW_KEY_ESCAPE;
    if (n == "space") return GLFW_KEY_SPACE;
    return -1;
}

std::string key_name(int key) {
    if (key >= GLFW_KEY_A && key <= GLFW_KEY_Z)
        return std::string(1, static_cast<char>('a' + key - GLFW_KEY_A));
    if (key >= GLFW_KEY_0 && key <= GLFW_KEY_9)
        return std::string(1, static_cast<char>('0' + key - GLFW_KEY_0));
    if (key >= GLFW_KEY_F1 && key <= GLFW_KEY_F12)
        return "f" + std::to_string(key - GLFW_KEY_F1 + 1);
    if (key == GLFW_KEY_ESCAPE) return "escape";
    if (key == GLFW_KEY_SPACE) return "space";
    return "";
}

const char* kViews[] = {"anterior", "posterior", "left", "right", "superior", "inferior"};

struct KeyPress {
    int key = 0;
    bool shift = false, ctrl = false;
};

}  // namespace

class Viewer {
  public:
    explicit Viewer(Options o) : opt_(std::move(o)) {}
    ~Viewer() { shutdown(); }
    int run();

  private:
    // ---- set-up ----
    bool open_window();
    void shutdown();
    void open_scene(const std::string& path, bool initial);
    void resolve_backend(const std::string& requested);
    // ---- per frame ----
    void frame();
    void apply_replay();
    void run_command(const std::vector<std::string>& a, int line);
    void camera_input();
    void key_input();
    void handle_key(const KeyPress& k);
    void panels();
    void tissue_panel(size_t i);
    void tf_editor();
    void orientation_marker();
    void sync_and_render();
    void take_screenshot(const std::string& path);
    Image read_back();  // the window's back buffer as drawn this frame
    // ---- camera ----
    void set_view(const std::string& view);
    void reset_camera();
    void rotate(double dx, double dy);
    void pan(double dx, double dy);
    void zoom(double factor);
    void spin(double dx);
    // ---- helpers ----
    void error(const std::string& msg);
    void note(const std::string& msg);
    void tf_edit_started();
    std::string signature() const;
    int find_tissue(const std::string& name) const;
    std::string free_screenshot_name() const;
    void estimate_error();
    void save_scene(const std::string& path, bool overwrite);
    void commit_history();  // records the edits made since the last frame without a held widget
    bool undo();
    bool redo();
    void reset_history();
    void write_turntable(const std::string& path, int frames, bool overwrite);
    int run_bench();

    Options opt_;
    GLFWwindow* win_ = nullptr;
    bool imgui_ = false;
    vtkSmartPointer<vtkGenericOpenGLRenderWindow> rw_;
    vtkSmartPointer<vtkRenderer> ren_;
    vtkSmartPointer<ViewerOutput> log_;
    VtkScene vtk_;
    ViewModel model_;
    std::optional<Scene> scene_;
    std::string plan_text_, backend_why_, requested_backend_;
    std::string gl_renderer_;
    // messages shown in the window
    std::string error_;
    std::vector<std::string> notes_;
    // input
    std::vector<KeyPress> keys_;
    int drag_button_ = -1;
    bool wheel_this_frame_ = false;
    bool show_ui_ = true;
    bool quit_ = false;
    // replay / record
    std::vector<ReplayEvent> replay_;
    size_t replay_next_ = 0;
    bool replay_mouse_ = false;
    double replay_x_ = 0, replay_y_ = 0;
    int replay_buttons_ = 0;
    std::string replay_mod_;  // "shift", "ctrl" or ""
    std::ofstream record_;
    double rec_x_ = -1, rec_y_ = -1;
    int rec_buttons_ = -1;
    std::string rec_mod_;
    // TF editor
    int selected_ = 0;
    int drag_point_ = -1, drag_stop_ = -1, sel_stop_ = -1;
    bool wl_drag_ = false;
    TransferFunction wl_base_;
    ImVec2 wl_start_;
    bool tf_group_ = false;
    std::string tf_path_ = "tf.json";
    bool tf_overwrite_ = false;
    std::string scene_path_;
    std::string save_path_ = "edited_scene.json";
    bool save_overwrite_ = false;
    // render state
    std::string last_sig_;
    vtkMTimeType last_cam_mtime_ = 0;
    int last_w_ = 0, last_h_ = 0;
    int vtk_w_ = 0, vtk_h_ = 0;  // the size VTK last rendered at
    bool last_coarse_ = false;
    bool rendered_once_ = false;
    bool coarse_enabled_ = true;
    float coarse_step_ = 2.0f;  // sample distance factor while dragging
    int coarse_factor_ = 2;     // the image divisor of the current coarse frames
    // Auto: the divisor that brings a coarse frame's render under this, from the last full one.
    static constexpr double kCoarseBudgetMs = 25.0;
    double last_ms_ = 0, last_full_ms_ = 0, last_coarse_ms_ = 0;
    int frame_ = 0;
    std::string pending_screenshot_;
    bool grab_ = false;  // read the frame back into grabbed_ before the swap (bench)
    Image grabbed_;
    double grab_ms_ = 0;  // the read-back's time, left out of the bench's frame times
    std::string error_estimate_;
    bool turntable_request_ = false;
    // One history for the whole window: order_ lists the edits as made, -1 a panel edit (its
    // state in panel_undo_), i >= 0 a step of tissue i's transfer function (in its
    // TfEditModel); undo takes the last one back, whichever kind it is.
    PanelState panel_committed_;
    std::vector<PanelState> panel_undo_, panel_redo_;
    std::vector<int> order_, redo_order_;
    std::vector<long> tf_edits_seen_;
};

// ---------------------------------------------------------------------------------------------

bool Viewer::open_window() {
    glfwSetErrorCallback([](int, const char*) {});
    // An X server started without -noreset (Xvfb under xvfb-run, as the tests run it) resets
    // when its last client leaves and drops a connection made meanwhile: XOpenDisplay fails
    // for a moment, longer on a busy machine. With a display named, try for up to two
    // seconds before saying there is none (as gl_context.cpp does for `mvr render`).
    const char* display = std::getenv("DISPLAY");
    const int attempts = display && *display ? 20 : 1;
    bool up = false;
    for (int attempt = 0; attempt < attempts && !(up = glfwInit()); ++attempt)
        if (attempt + 1 < attempts) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (!up) {
        const char* why = nullptr;
        glfwGetError(&why);
        std::fprintf(stderr,
                     "mvr view: cannot open a window: %s (no X display? DISPLAY=%s; run on a "
                     "desktop or under xvfb-run)\n",
                     why ? why : "glfwInit failed",
                     std::getenv("DISPLAY") ? std::getenv("DISPLAY") : "unset");
        return false;
    }
    glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
    glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 2);
    glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
    glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
    glfwWindowHint(GLFW_DEPTH_BITS, 24);
    glfwWindowHint(GLFW_STENCIL_BITS, 8);
    glfwWindowHint(GLFW_ALPHA_BITS, 8);
    glfwWindowHint(GLFW_SAMPLES, 0);
    win_ = glfwCreateWindow(opt_.width, opt_.height, "mvr view", nullptr, nullptr);
    if (!win_) {
        const char* why = nullptr;
        glfwGetError(&why);
        std::fprintf(stderr, "mvr view: cannot create an OpenGL 3.2 window: %s\n",
                     why ? why : "unknown");
        return false;
    }
    glfwMakeContextCurrent(win_);
    glfwSwapInterval(0);
    glfwSetWindowUserPointer(win_, this);
    // Ours first: ImGui's callbacks call the ones installed before them.
    glfwSetKeyCallback(win_, [](GLFWwindow* w, int key, int, int action, int mods) {
        auto* self = static_cast<Viewer*>(glfwGetWindowUserPointer(w));
        if (action != GLFW_PRESS && action != GLFW_REPEAT) return;
        self->keys_.push_back({key, (mods & GLFW_MOD_SHIFT) != 0, (mods & GLFW_MOD_CONTROL) != 0});
    });

    log_ = vtkSmartPointer<ViewerOutput>::New();
    vtkOutputWindow::SetInstance(log_);
    rw_ = vtkSmartPointer<vtkGenericOpenGLRenderWindow>::New();
    rw_->SetOwnContext(false);
    rw_->SetMultiSamples(0);
    int fw = 0, fh = 0;
    glfwGetFramebufferSize(win_, &fw, &fh);
    rw_->SetSize(fw, fh);
    rw_->SetIsCurrent(true);
    rw_->SetReadyForRendering(true);
    rw_->SetFrameBlitModeToNoBlit();  // we blit, scaled when the frame was coarse
    rw_->OpenGLInitContext();
    ren_ = vtkSmartPointer<vtkRenderer>::New();
    rw_->AddRenderer(ren_);
    const GLubyte* r = glGetString(GL_RENDERER);
    gl_renderer_ = r ? reinterpret_cast<const char*>(r) : "";

    IMGUI_CHECKVERSION();
    ImGui::CreateContext();
    ImGuiIO& io = ImGui::GetIO();
    io.IniFilename = nullptr;
    ImGui::StyleColorsDark();
    ImGui::GetStyle().Alpha = 0.95f;
    ImGui_ImplGlfw_InitForOpenGL(win_, true);
    ImGui_ImplOpenGL3_Init("#version 150");
    imgui_ = true;
    return true;
}

void Viewer::shutdown() {
    if (imgui_) {
        ImGui_ImplOpenGL3_Shutdown();
        ImGui_ImplGlfw_Shutdown();
        ImGui::DestroyContext();
        imgui_ = false;
    }
    if (win_) {
        vtk_ = VtkScene();
        if (rw_) rw_->Finalize();
        ren_ = nullptr;
        rw_ = nullptr;
        glfwDestroyWindow(win_);
        win_ = nullptr;
        glfwTerminate();
    }
    vtkOutputWindow::SetInstance(nullptr);
}

void Viewer::error(const std::string& msg) {
    error_ = msg;
    std::fprintf(stderr, "mvr view: error: %s\n", msg.c_str());
}

void Viewer::note(const std::string& msg) {
    notes_.push_back(msg);
    if (notes_.size() > 6) notes_.erase(notes_.begin());
    std::fprintf(stderr, "mvr view: %s\n", msg.c_str());
}

void Viewer::resolve_backend(const std::string& requested) {
    requested_backend_ = requested;
    if (requested == "auto") {
        gl::GlInfo info;
        info.ok = true;
        info.renderer = gl_renderer_;
        std::string why;
        model_.backend = gl::auto_backend(info, &why);
        backend_why_ = "auto: " + why;
    } else {
        model_.backend = requested;
        backend_why_ =
            opt_.backend.empty() ? "the scene's render.backend" : "--backend " + requested;
    }
}

void Viewer::open_scene(const std::string& path, bool initial) {
    std::optional<Scene> s;
    try {
        s = load_viewer_scene(path);
    } catch (const std::exception& e) {
        // The viewer keeps what it had; a first scene that fails leaves the default.
        error(e.what());
        if (!initial || scene_) return;
        try {
            s = load_viewer_scene("default");
        } catch (const std::exception& e2) {
            error(std::string(e.what()) + "; and the default scene: " + e2.what());
            return;
        }
    }
    if (!initial) error_.clear();
    scene_ = std::move(s);
    scene_path_ = path;
    plan_text_ = scene_->plan.str();
    model_.reset(scene_->plan.volumes, scene_settings(*scene_), scene_backend(*scene_));
    resolve_backend(opt_.backend.empty() ? scene_backend(*scene_) : opt_.backend);
    for (const auto& n : scene_->plan.notes) note(n);
    const auto& bg = scene_->desc.background;
    ren_->SetBackground(bg[0], bg[1], bg[2]);
    vtk_.build(ren_, scene_->plan.volumes);
    reset_history();
    selected_ = 0;
    drag_point_ = drag_stop_ = sel_stop_ = -1;
    last_sig_.clear();
    reset_camera();
    if (!initial) note("opened " + (path.empty() ? std::string("default") : path));
}

// ---- camera -----------------------------------------------------------------------------------

void Viewer::set_view(const std::string& view) {
    if (!scene_) return;
    CameraDesc c;
    c.view = view;
    int w = 1, h = 1;
    glfwGetFramebufferSize(win_, &w, &h);
    Camera cam = scene_camera(c, model_.visible_volumes(), static_cast<double>(w) / std::max(h, 1));
    vtkconv::camera_to_vtk(cam, ren_->GetActiveCamera());
    ren_->ResetCameraClippingRange();
}

void Viewer::reset_camera() {
    if (!scene_) return;
    int w = 1, h = 1;
    glfwGetFramebufferSize(win_, &w, &h);
    // The scene's own camera, fitted like `mvr render` fits it (to the plan's volumes).
    Camera cam = scene_camera(scene_->desc.camera, scene_->plan.volumes,
                              static_cast<double>(w) / std::max(h, 1));
    vtkconv::camera_to_vtk(cam, ren_->GetActiveCamera());
    ren_->ResetCameraClippingRange();
}

void Viewer::rotate(double dx, double dy) {
    vtkCamera* c = ren_->GetActiveCamera();
    c->Azimuth(-0.4 * dx);
    c->Elevation(0.4 * dy);
    c->OrthogonalizeViewUp();
    ren_->ResetCameraClippingRange();
}

void Viewer::pan(double dx, double dy) {
    vtkCamera* c = ren_->GetActiveCamera();
    int w = 1, h = 1;
    glfwGetFramebufferSize(win_, &w, &h);
    double pos[3], fp[3], up[3], dop[3];
    c->GetPosition(pos);
    c->GetFocalPoint(fp);
    c->GetViewUp(up);
    c->GetDirectionOfProjection(dop);
    Vec3 u{up[0], up[1], up[2]}, d{dop[0], dop[1], dop[2]};
    Vec3 right = normalize(cross(d, u));
    double dist = c->GetDistance();
    double per_px = c->GetParallelProjection()
                        ? 2.0 * c->GetParallelScale() / h
                        : 2.0 * dist * std::tan(c->GetViewAngle() * M_PI / 360.0) / h;
    Vec3 m = right * (-dx * per_px) + u * (dy * per_px);
    c->SetPosition(pos[0] + m.x, pos[1] + m.y, pos[2] + m.z);
    c->SetFocalPoint(fp[0] + m.x, fp[1] + m.y, fp[2] + m.z);
    ren_->ResetCameraClippingRange();
}

void Viewer::spin(double dx) {
    ren_->GetActiveCamera()->Roll(-0.4 * dx);
    ren_->ResetCameraClippingRange();
}

void Viewer::zoom(double factor) {
    vtkCamera* c = ren_->GetActiveCamera();
    if (c->GetParallelProjection())
        c->SetParallelScale(c->GetParallelScale() / factor);
    else
        c->Dolly(factor);
    ren_->ResetCameraClippingRange();
}

// ---- input ------------------------------------------------------------------------------------

void Viewer::apply_replay() {
    ImGuiIO& io = ImGui::GetIO();
    while (replay_next_ < replay_.size() && replay_[replay_next_].frame <= frame_) {
        const ReplayEvent& e = replay_[replay_next_++];
        if (e.kind == "mouse") {
            replay_mouse_ = true;
            replay_x_ = e.x, replay_y_ = e.y, replay_buttons_ = e.buttons;
            replay_mod_ = e.args.empty() ? "" : e.args[0];
        } else if (e.kind == "wheel") {
            io.MouseWheel += static_cast<float>(e.x);
        } else if (e.kind == "key") {
            KeyPress k;
            k.key = key_from_name(e.args[0]);
            if (k.key < 0) {
                error(opt_.replay + ":" + std::to_string(e.line) + ": unknown key \"" + e.args[0] +
                      "\"");
                continue;
            }
            k.shift = e.args.size() > 1 && e.args[1] == "shift";
            k.ctrl = e.args.size() > 1 && e.args[1] == "ctrl";
            keys_.push_back(k);
        } else if (e.kind == "do") {
            run_command(e.args, e.line);
        }
    }
    if (replay_mouse_) {
        // Replayed input replaces the real pointer (the backend has just read it).
        io.MousePos = ImVec2(static_cast<float>(replay_x_), static_cast<float>(replay_y_));
        io.MouseDown[0] = (replay_buttons_ & 1) != 0;
        io.MouseDown[1] = (replay_buttons_ & 2) != 0;
        io.MouseDown[2] = (replay_buttons_ & 4) != 0;
        io.KeyShift = replay_mod_ == "shift";
        io.KeyCtrl = replay_mod_ == "ctrl";
    }
}

int Viewer::find_tissue(const std::string& name) const {
    for (size_t i = 0; i < model_.tissues.size(); ++i)
        if (model_.tissues[i].name == name) return static_cast<int>(i);
    return -1;
}

void Viewer::run_command(const std::vector<std::string>& a, int line) {
    const std::string where = opt_.replay + ":" + std::to_string(line) + ": ";
    auto need = [&](size_t n) {
        if (a.size() != n) {
            error(where + "\"" + a[0] + "\" takes " + std::to_string(n - 1) + " argument(s)");
            return false;
        }
        return true;
    };
    auto tissue = [&](const std::string& n) {
        int t = find_tissue(n);
        if (t < 0) error(where + "no tissue \"" + n + "\"");
        return t;
    };
    auto num = [&](const std::string& s) { return strtod_c(s.c_str(), nullptr); };
    const std::string& c = a[0];
    int t = -1;
    if (c == "toggle" && need(2) && (t = tissue(a[1])) >= 0) {
        model_.tissues[t].visible = !model_.tissues[t].visible;
    } else if (c == "opacity" && need(3) && (t = tissue(a[1])) >= 0) {
        model_.tissues[t].opacity_scale = static_cast<float>(num(a[2]));
    } else if (c == "tf-add" && need(4) && (t = tissue(a[1])) >= 0) {
        model_.tissues[t].tf.add_opacity(num(a[2]), num(a[3]));
    } else if (c == "tf-wl" && need(4) && (t = tissue(a[1])) >= 0) {
        model_.tissues[t].tf.window_level(num(a[2]), num(a[3]));
    } else if (c == "tf-undo" && need(2) && (t = tissue(a[1])) >= 0) {
        model_.tissues[t].tf.undo();
    } else if (c == "tf-redo" && need(2) && (t = tissue(a[1])) >= 0) {
        model_.tissues[t].tf.redo();
    } else if (c == "tf-load" && need(3) && (t = tissue(a[1])) >= 0) {
        try {
            std::vector<std::string> notes;
            model_.tissues[t].tf.load(a[2], &notes);
            for (const auto& n : notes) note(n);
        } catch (const std::exception& e) {
            error(e.what());
        }
    } else if (c == "select" && need(2) && (t = tissue(a[1])) >= 0) {
        selected_ = t;
    } else if (c == "open" && need(2)) {
        open_scene(a[1], false);
    } else if (c == "view" && need(2)) {
        set_view(a[1]);
    } else if (c == "reset" && need(1)) {
        reset_camera();
    } else if (c == "explode" && need(2)) {
        model_.explode = static_cast<float>(std::clamp(num(a[1]), -1.0, 3.0));
    } else if (c == "hide-ui" && need(1)) {
        show_ui_ = false;
    } else if (c == "show-ui" && need(1)) {
        show_ui_ = true;
    } else if (c == "screenshot" && need(2)) {
        pending_screenshot_ = a[1];
    } else if (c == "undo" && need(1)) {
        commit_history();
        undo();
    } else if (c == "redo" && need(1)) {
        commit_history();
        redo();
    } else if (c == "step" && need(2)) {
        model_.settings.sample_distance = std::max(0.01, num(a[1]));
    } else if (c == "estimate-error" && need(1)) {
        estimate_error();
        std::printf("error estimate: %s\n", error_estimate_.c_str());
    } else if (c == "save" && (a.size() == 2 || a.size() == 3)) {
        save_scene(a[1], a.size() == 3 && a[2] == "overwrite");
    } else if (c != "toggle" && c != "opacity" && c != "tf-add" && c != "tf-wl" && c != "tf-undo" &&
               c != "tf-redo" && c != "tf-load" && c != "select" && c != "open" && c != "view" &&
               c != "reset" && c != "explode" && c != "hide-ui" && c != "show-ui" &&
               c != "screenshot" && c != "save" && c != "estimate-error" && c != "step" &&
               c != "undo" && c != "redo") {
        error(where + "unknown command \"" + c + "\"");
    }
}

void Viewer::camera_input() {
    ImGuiIO& io = ImGui::GetIO();
    wheel_this_frame_ = false;
    bool started = false;
    if (drag_button_ < 0 && !io.WantCaptureMouse) {
        for (int b = 0; b < 3; ++b)
            if (io.MouseClicked[b]) drag_button_ = b, started = true;
    }
    if (drag_button_ >= 0 && !io.MouseDown[drag_button_]) drag_button_ = -1;
    // The press's own frame moves nothing: its delta is the pointer's way to the press (one
    // jump when the move and the press arrive in one frame, as with xdotool).
    if (drag_button_ >= 0 && !started) {
        double dx = io.MouseDelta.x, dy = io.MouseDelta.y;
        if (!std::isfinite(dx) || !std::isfinite(dy) || std::fabs(dx) > 1e4) dx = dy = 0;
        if (dx != 0 || dy != 0) {
            if (drag_button_ == 2 || (drag_button_ == 0 && io.KeyShift))
                pan(dx, dy);
            else if (drag_button_ == 1)
                zoom(std::pow(1.01, -dy));
            else if (drag_button_ == 0 && io.KeyCtrl)
                spin(dx);  // VTK's trackball: ctrl + left spins about the view direction
            else
                rotate(dx, dy);
        }
    }
    if (!io.WantCaptureMouse && io.MouseWheel != 0) {
        zoom(std::pow(1.1, io.MouseWheel));
        wheel_this_frame_ = true;
    }
}

void Viewer::handle_key(const KeyPress& k) {
    if (k.key >= GLFW_KEY_1 && k.key <= GLFW_KEY_6) {
        set_view(kViews[k.key - GLFW_KEY_1]);
    } else if (k.key == GLFW_KEY_R) {
        reset_camera();
    } else if (k.key == GLFW_KEY_H) {
        show_ui_ = !show_ui_;
    } else if (k.key >= GLFW_KEY_F1 && k.key <= GLFW_KEY_F9) {
        size_t t = static_cast<size_t>(k.key - GLFW_KEY_F1);
        if (t < model_.tissues.size()) model_.tissues[t].visible = !model_.tissues[t].visible;
    } else if (k.ctrl && k.key == GLFW_KEY_Z) {
        commit_history();
        if (k.shift)
            redo();
        else
            undo();
    } else if (k.ctrl && k.key == GLFW_KEY_Y) {
        commit_history();
        redo();
    } else if (k.key == GLFW_KEY_Q) {
        quit_ = true;
    }
}

void Viewer::key_input() {
    const ImGuiIO& io = ImGui::GetIO();
    std::vector<KeyPress> keys;
    keys.swap(keys_);
    for (const auto& k : keys) {
        if (record_.is_open()) {
            std::string n = key_name(k.key);
            if (!n.empty())
                record_ << frame_ << " key " << n
                        << (k.ctrl    ? " ctrl"
                            : k.shift ? " shift"
                                      : "")
                        << "\n";
        }
        // Typing into a text field is ImGui's; replayed keys always reach the viewer.
        if (io.WantCaptureKeyboard && !replay_mouse_ && replay_.empty()) continue;
        handle_key(k);
    }
}

// ---- panels -----------------------------------------------------------------------------------

void Viewer::tf_edit_started() {
    if (!tf_group_ && selected_ < static_cast<int>(model_.tissues.size())) {
        model_.tissues[selected_].tf.begin();
        tf_group_ = true;
    }
}

void Viewer::panels() {
    ImGui::SetNextWindowPos(ImVec2(8, 8), ImGuiCond_FirstUseEver);
    ImGui::SetNextWindowSize(ImVec2(340, static_cast<float>(opt_.height) - 16),
                             ImGuiCond_FirstUseEver);
    ImGui::Begin("mvr view");
    if (!error_.empty()) {
        ImGui::PushStyleColor(ImGuiCol_Text, ImVec4(1.0f, 0.45f, 0.4f, 1.0f));
        ImGui::TextWrapped("%s", error_.c_str());
        ImGui::PopStyleColor();
        if (ImGui::SmallButton("dismiss")) error_.clear();
        ImGui::Separator();
    }
    ImGui::BeginDisabled(order_.empty());
    if (ImGui::Button("Undo (ctrl+z)")) undo();
    ImGui::EndDisabled();
    ImGui::SameLine();
    ImGui::BeginDisabled(redo_order_.empty());
    if (ImGui::Button("Redo (ctrl+y)")) redo();
    ImGui::EndDisabled();
    ImGui::SameLine();
    ImGui::TextDisabled("%zu edit(s)", order_.size());
    if (ImGui::CollapsingHeader("Scene", ImGuiTreeNodeFlags_DefaultOpen)) {
        ImGui::SetNextItemWidth(220);
        ImGui::InputText("##scene", &scene_path_);
        ImGui::SameLine();
        if (ImGui::Button("Open")) open_scene(scene_path_, false);
        ImGui::TextDisabled("a scene config or \"default\"");
        ImGui::SetNextItemWidth(220);
        ImGui::InputText("##save", &save_path_);
        ImGui::SameLine();
        if (ImGui::Button("Save")) save_scene(save_path_, save_overwrite_);
        ImGui::SameLine();
        ImGui::Checkbox("overwrite##scene", &save_overwrite_);
        ImGui::TextDisabled("the edited scene, for mvr render");
    }
    if (ImGui::CollapsingHeader("Camera", ImGuiTreeNodeFlags_DefaultOpen)) {
        const char* labels[] = {"Anterior", "Posterior", "Left", "Right", "Superior", "Inferior"};
        for (int v = 0; v < 6; ++v) {
            if (v % 3) ImGui::SameLine();
            if (ImGui::Button(labels[v], ImVec2(90, 0))) set_view(kViews[v]);
        }
        if (ImGui::Button("Reset (r)", ImVec2(90, 0))) reset_camera();
        ImGui::SameLine();
        ImGui::TextDisabled("keys 1-6: views");
        vtkCamera* c = ren_->GetActiveCamera();
        bool par = c->GetParallelProjection() != 0;
        if (ImGui::Checkbox("parallel projection", &par)) {
            if (par) {
                c->SetParallelScale(c->GetDistance() * std::tan(c->GetViewAngle() * M_PI / 360.0));
            }
            c->SetParallelProjection(par);
        }
    }
    if (ImGui::CollapsingHeader("Rendering", ImGuiTreeNodeFlags_DefaultOpen)) {
        RenderSettings& st = model_.settings;
        const char* overlaps[] = {"sequential", "weighted", "extinction"};
        int ov = static_cast<int>(st.overlap);
        if (ImGui::Combo("overlap", &ov, overlaps, 3)) st.overlap = static_cast<OverlapMode>(ov);
        ImGui::SliderInt("K (subspace)", &st.subspace_length, 1, 256);
        float sd = static_cast<float>(st.sample_distance);
        if (ImGui::SliderFloat("sample distance", &sd, 0.1f, 5.0f, "%.2f mm",
                               ImGuiSliderFlags_Logarithmic))
            st.sample_distance = std::max(0.01f, sd);
        const char* integrators[] = {"exponential", "preintegrated", "trapezoid", "adaptive"};
        int in = static_cast<int>(st.integrator);
        if (ImGui::Combo("integrator", &in, integrators, 4))
            st.integrator = static_cast<Integrator>(in);
        const char* backends[] = {"cpu", "gl"};
        int be = model_.backend == "gl" ? 1 : 0;
        if (ImGui::Combo("backend", &be, backends, 2)) {
            model_.backend = backends[be];
            backend_why_ = "chosen in the panel";
        }
        ImGui::TextDisabled("backend: %s (%s)", model_.backend.c_str(), backend_why_.c_str());
        ImGui::SliderFloat("explode", &model_.explode, -1.0f, 3.0f, "%.2f");
        if (ImGui::IsItemHovered())
            ImGui::SetTooltip(
                "0: as loaded; > 0 tissues move apart; -1: centres together (overlap)");
        ImGui::Checkbox("coarse while dragging", &coarse_enabled_);
        ImGui::SetNextItemWidth(120);
        ImGui::SliderInt("image /", &opt_.coarse, 0, 4, opt_.coarse == 0 ? "auto" : "%d");
        ImGui::SameLine();
        ImGui::SetNextItemWidth(80);
        ImGui::SliderFloat("step x", &coarse_step_, 1.0f, 4.0f, "%.1f");
        if (last_coarse_)
            ImGui::Text("frame: %.0f ms (coarse: image /%d, step x%.1f)", last_ms_, coarse_factor_,
                        coarse_step_);
        else
            ImGui::Text("frame: %.0f ms (full quality)", last_ms_);
        ImGui::TextDisabled("last full %.0f ms, last coarse %.0f ms", last_full_ms_,
                            last_coarse_ms_);
        if (ImGui::Button("Estimate error")) estimate_error();
        if (!error_estimate_.empty()) {
            ImGui::SameLine();
            ImGui::TextWrapped("%s", error_estimate_.c_str());
        }
        if (ImGui::Button("Screenshot")) pending_screenshot_ = free_screenshot_name();
        ImGui::SameLine();
        if (ImGui::Button("Turntable video")) turntable_request_ = true;
        if (ImGui::IsItemHovered())
            ImGui::SetTooltip("72 full-quality frames around the view up, 24 fps, Motion-JPEG AVI");
    }
    if (ImGui::CollapsingHeader("Tissues", ImGuiTreeNodeFlags_DefaultOpen)) {
        for (size_t i = 0; i < model_.tissues.size(); ++i) tissue_panel(i);
    }
    if (ImGui::CollapsingHeader("Render plan")) ImGui::TextUnformatted(plan_text_.c_str());
    if (!notes_.empty() && ImGui::CollapsingHeader("Messages")) {
        for (const auto& n : notes_) ImGui::TextWrapped("%s", n.c_str());
    }
    ImGui::End();
    if (!model_.tissues.empty()) tf_editor();
}

void Viewer::tissue_panel(size_t i) {
    TissueEdit& t = model_.tissues[i];
    ImGui::PushID(static_cast<int>(i));
    ImGui::Checkbox("##vis", &t.visible);
    if (ImGui::IsItemHovered()) ImGui::SetTooltip("visible (F%zu)", i + 1);
    ImGui::SameLine();
    if (ImGui::Selectable(t.name.c_str(), selected_ == static_cast<int>(i), 0, ImVec2(120, 0))) {
        selected_ = static_cast<int>(i);
        drag_point_ = drag_stop_ = sel_stop_ = -1;
    }
    ImGui::SameLine();
    ImGui::SetNextItemWidth(-1);
    ImGui::SliderFloat("##op", &t.opacity_scale, 0.0f, 2.0f, "opacity x%.2f");
    if (ImGui::TreeNode("more")) {
        ImGui::ColorEdit3("tint", t.tint, ImGuiColorEditFlags_NoInputs);
        static const std::vector<std::string> names = all_presets();
        if (ImGui::BeginCombo("preset", t.preset.empty() ? "(choose)" : t.preset.c_str())) {
            for (const auto& n : names) {
                if (ImGui::Selectable(n.c_str(), n == t.preset)) {
                    try {
                        t.tf.set(named_preset(n));
                        t.preset = n;
                    } catch (const std::exception& e) {
                        error(e.what());
                    }
                }
            }
            ImGui::EndCombo();
        }
        ImGui::DragFloat3("translate", t.translate, 0.5f, -1000, 1000, "%.1f mm");
        ImGui::DragFloat3("rotate", t.rotate, 0.5f, -180, 180, "%.1f deg");
        if (ImGui::SmallButton("reset transform")) {
            for (int k = 0; k < 3; ++k) t.translate[k] = t.rotate[k] = 0;
        }
        ImGui::TreePop();
    }
    ImGui::PopID();
}

void Viewer::tf_editor() {
    if (selected_ >= static_cast<int>(model_.tissues.size())) selected_ = 0;
    TissueEdit& t = model_.tissues[selected_];
    TfEditModel& m = t.tf;
    const float ww = 470;
    ImGui::SetNextWindowPos(
        ImVec2(static_cast<float>(opt_.width) - ww - 8, static_cast<float>(opt_.height) - 330),
        ImGuiCond_FirstUseEver);
    ImGui::SetNextWindowSize(ImVec2(ww, 322), ImGuiCond_FirstUseEver);
    ImGui::Begin("Transfer function");
    ImGui::Text("%s", t.name.c_str());
    ImGui::SameLine();
    ImGui::TextDisabled("(%zu voxels in the mask; histogram log scale)", t.hist.voxels);

    const float cw = std::max(100.0f, ImGui::GetContentRegionAvail().x), ch = 140, bar = 18;
    ImDrawList* dl = ImGui::GetWindowDrawList();
    const ImVec2 p0 = ImGui::GetCursorScreenPos();
    const double lo = m.lo(), hi = m.hi();
    auto to_px = [&](double x, double a) {
        return ImVec2(p0.x + static_cast<float>((x - lo) / (hi - lo)) * cw,
                      p0.y + (1.0f - static_cast<float>(a)) * ch);
    };
    auto from_px = [&](ImVec2 p, double* x, double* a) {
        *x = lo + (p.x - p0.x) / cw * (hi - lo);
        *a = 1.0 - (p.y - p0.y) / ch;
    };
    ImGui::InvisibleButton("tfcanvas", ImVec2(cw, ch),
                           ImGuiButtonFlags_MouseButtonLeft | ImGuiButtonFlags_MouseButtonRight |
                               ImGuiButtonFlags_MouseButtonMiddle);
    const bool hovered = ImGui::IsItemHovered(), active = ImGui::IsItemActive();
    dl->AddRectFilled(p0, ImVec2(p0.x + cw, p0.y + ch), IM_COL32(25, 25, 30, 255));
    // Histogram (log counts) behind the curve.
    const auto& hl = t.hist.log_norm;
    if (!hl.empty() && t.hist.hi > t.hist.lo) {
        for (size_t b = 0; b < hl.size(); ++b) {
            double x0 = t.hist.lo + (t.hist.hi - t.hist.lo) * b / hl.size();
            double x1 = t.hist.lo + (t.hist.hi - t.hist.lo) * (b + 1) / hl.size();
            ImVec2 a0 = to_px(x0, hl[b]), a1 = to_px(x1, 0);
            dl->AddRectFilled(ImVec2(a0.x, a0.y), ImVec2(std::max(a1.x, a0.x + 1), a1.y),
                              IM_COL32(90, 90, 100, 255));
        }
    }
    const TransferFunction& f = m.tf();
    // Opacity curve, extended flat to the ends.
    {
        std::vector<ImVec2> pts;
        pts.push_back(to_px(lo, f.opacity.front().a));
        for (const auto& p : f.opacity) pts.push_back(to_px(p.x, p.a));
        pts.push_back(to_px(hi, f.opacity.back().a));
        dl->AddPolyline(pts.data(), static_cast<int>(pts.size()), IM_COL32(240, 240, 240, 255), 0,
                        2.0f);
        for (size_t i = 0; i < f.opacity.size(); ++i) {
            Rgb c = f.color_at(f.opacity[i].x);
            ImU32 col = IM_COL32(static_cast<int>(c.r * 255), static_cast<int>(c.g * 255),
                                 static_cast<int>(c.b * 255), 255);
            ImVec2 q = to_px(f.opacity[i].x, f.opacity[i].a);
            dl->AddCircleFilled(q, 5, col);
            dl->AddCircle(q, 5,
                          static_cast<int>(i) == drag_point_ ? IM_COL32(255, 255, 0, 255)
                                                             : IM_COL32(0, 0, 0, 255));
        }
    }
    ImGuiIO& io = ImGui::GetIO();
    double mx, ma;
    from_px(io.MousePos, &mx, &ma);
    const double rx = 7.0 / cw * (hi - lo), ra = 7.0 / ch;
    if (hovered && ImGui::IsMouseClicked(0)) {
        tf_edit_started();
        if (io.KeyCtrl || io.KeyShift) {
            wl_drag_ = true;
        } else {
            int i = m.find_opacity(mx, ma, rx, ra);
            drag_point_ = i >= 0 ? i : m.add_opacity(mx, ma);
        }
    }
    if (hovered && ImGui::IsMouseClicked(2)) {
        tf_edit_started();
        wl_drag_ = true;
    }
    if (wl_drag_ && (ImGui::IsMouseClicked(0) || ImGui::IsMouseClicked(2))) {
        wl_base_ = m.tf();
        wl_start_ = io.MousePos;
    }
    if (hovered && ImGui::IsMouseClicked(1)) {
        int i = m.find_opacity(mx, ma, rx, ra);
        if (i >= 0) m.delete_opacity(i);
        drag_point_ = -1;
    }
    if (active && drag_point_ >= 0 && ImGui::IsMouseDown(0))
        drag_point_ = m.move_opacity(drag_point_, mx, ma);
    if (active && wl_drag_) {
        // Horizontal: level (shift), vertical: window (up narrows, as in Slicer).
        double shift = (io.MousePos.x - wl_start_.x) / cw * (hi - lo);
        double scale = std::exp((io.MousePos.y - wl_start_.y) / 100.0);
        m.window_level_from(wl_base_, shift, scale);
    }
    if (!active) drag_point_ = -1, wl_drag_ = false;
    if (hovered)
        ImGui::SetTooltip(
            "x %.4g  opacity %.3f\nclick: add / drag a point, right click: delete\n"
            "ctrl+drag or middle drag: window/level",
            mx, std::clamp(ma, 0.0, 1.0));

    // Colour bar with its stops.
    const ImVec2 b0 = ImGui::GetCursorScreenPos();
    ImGui::InvisibleButton("tfcolor", ImVec2(cw, bar),
                           ImGuiButtonFlags_MouseButtonLeft | ImGuiButtonFlags_MouseButtonRight);
    const bool bh = ImGui::IsItemHovered(), ba = ImGui::IsItemActive();
    const int segs = 128;
    for (int s = 0; s < segs; ++s) {
        Rgb c = f.color_at(lo + (hi - lo) * (s + 0.5) / segs);
        dl->AddRectFilled(ImVec2(b0.x + cw * s / segs, b0.y),
                          ImVec2(b0.x + cw * (s + 1) / segs + 1, b0.y + bar),
                          IM_COL32(static_cast<int>(c.r * 255), static_cast<int>(c.g * 255),
                                   static_cast<int>(c.b * 255), 255));
    }
    for (size_t i = 0; i < f.color.size(); ++i) {
        float x = b0.x + static_cast<float>((f.color[i].x - lo) / (hi - lo)) * cw;
        ImU32 edge =
            static_cast<int>(i) == sel_stop_ ? IM_COL32(255, 255, 0, 255) : IM_COL32(0, 0, 0, 255);
        dl->AddTriangleFilled(ImVec2(x, b0.y + bar - 8), ImVec2(x - 5, b0.y + bar + 2),
                              ImVec2(x + 5, b0.y + bar + 2), edge);
    }
    double bx = lo + (io.MousePos.x - b0.x) / cw * (hi - lo);
    if (bh && ImGui::IsMouseClicked(0)) {
        tf_edit_started();
        int i = m.find_color(bx, rx);
        if (i < 0) i = m.add_color_at(bx);
        sel_stop_ = drag_stop_ = i;
    }
    if (bh && ImGui::IsMouseClicked(1)) {
        int i = m.find_color(bx, rx);
        if (i >= 0 && m.delete_color(i)) sel_stop_ = -1;
    }
    if (ba && drag_stop_ >= 0) drag_stop_ = m.move_color(drag_stop_, bx);
    if (!ba) drag_stop_ = -1;
    ImGui::Dummy(ImVec2(cw, 4));

    if (sel_stop_ >= 0 && sel_stop_ < static_cast<int>(m.tf().color.size())) {
        const ColorPoint& cp = m.tf().color[sel_stop_];
        float col[3] = {static_cast<float>(cp.r), static_cast<float>(cp.g),
                        static_cast<float>(cp.b)};
        ImGui::SetNextItemWidth(200);
        if (ImGui::ColorEdit3("stop colour", col)) {
            tf_edit_started();
            m.set_color(sel_stop_, col[0], col[1], col[2]);
        }
        ImGui::SameLine();
        ImGui::TextDisabled("at %.4g", cp.x);
    } else {
        ImGui::TextDisabled("click the colour bar to add or pick a colour stop");
    }
    double wlo, whi;
    m.tf().range(&wlo, &whi);
    ImGui::Text("window %.4g  level %.4g", whi - wlo, 0.5 * (wlo + whi));
    ImGui::SameLine();
    ImGui::BeginDisabled(!m.can_undo());
    if (ImGui::Button("Undo")) m.undo();
    ImGui::EndDisabled();
    ImGui::SameLine();
    ImGui::BeginDisabled(!m.can_redo());
    if (ImGui::Button("Redo")) m.redo();
    ImGui::EndDisabled();
    ImGui::SetNextItemWidth(200);
    ImGui::InputText("##tfpath", &tf_path_);
    ImGui::SameLine();
    if (ImGui::Button("Load")) {
        try {
            std::vector<std::string> notes;
            m.load(tf_path_, &notes);
            for (const auto& n : notes) note(n);
            note("loaded " + tf_path_ + " into " + t.name);
        } catch (const std::exception& e) {
            error(e.what());
        }
    }
    ImGui::SameLine();
    if (ImGui::Button("Save")) {
        try {
            m.save(tf_path_, tf_overwrite_);
            note("saved " + t.name + " to " + tf_path_);
        } catch (const std::exception& e) {
            error(e.what());
        }
    }
    ImGui::SameLine();
    ImGui::Checkbox("overwrite", &tf_overwrite_);
    ImGui::End();
}

void Viewer::orientation_marker() {
    // Patient axes, LPS: +x left, +y posterior, +z superior, projected with the camera.
    vtkCamera* c = ren_->GetActiveCamera();
    double up[3], dop[3];
    c->GetViewUp(up);
    c->GetDirectionOfProjection(dop);
    Vec3 u{up[0], up[1], up[2]}, d{dop[0], dop[1], dop[2]};
    Vec3 r = normalize(cross(d, u));
    u = normalize(cross(r, d));
    ImDrawList* dl = ImGui::GetForegroundDrawList();
    const ImVec2 o(ImGui::GetIO().DisplaySize.x - 70.0f, 70.0f);
    const float len = 45;
    struct Axis {
        Vec3 e;
        const char* label;
        ImU32 col;
    };
    const Axis axes[] = {{{1, 0, 0}, "L", IM_COL32(230, 80, 80, 255)},
                         {{-1, 0, 0}, "R", IM_COL32(230, 80, 80, 255)},
                         {{0, 1, 0}, "P", IM_COL32(80, 210, 80, 255)},
                         {{0, -1, 0}, "A", IM_COL32(80, 210, 80, 255)},
                         {{0, 0, 1}, "S", IM_COL32(90, 140, 255, 255)},
                         {{0, 0, -1}, "I", IM_COL32(90, 140, 255, 255)}};
    // Farthest first, so the axes pointing at the viewer are drawn on top.
    std::vector<int> order = {0, 1, 2, 3, 4, 5};
    std::sort(order.begin(), order.end(),
              [&](int a, int b) { return dot(axes[a].e, d) > dot(axes[b].e, d); });
    dl->AddCircleFilled(o, len + 14, IM_COL32(0, 0, 0, 110));
    for (int i : order) {
        const Axis& a = axes[i];
        ImVec2 p(o.x + len * static_cast<float>(dot(a.e, r)),
                 o.y - len * static_cast<float>(dot(a.e, u)));
        bool away = dot(a.e, d) > 0.3;
        ImU32 col = away ? (a.col & 0x80FFFFFF) : a.col;
        dl->AddLine(o, p, col, 2.0f);
        dl->AddText(ImVec2(p.x - 4, p.y - 7), col, a.label);
    }
}

// ---- rendering --------------------------------------------------------------------------------

std::string Viewer::signature() const {
    std::string s;
    char buf[256];
    for (const auto& t : model_.tissues) {
        std::snprintf(buf, sizeof buf, "%d %g %g %g %g %g %g %g %g %g %g %d;", t.visible,
                      t.opacity_scale, t.tint[0], t.tint[1], t.tint[2], t.translate[0],
                      t.translate[1], t.translate[2], t.rotate[0], t.rotate[1], t.rotate[2],
                      t.tf.revision());
        s += buf;
    }
    const RenderSettings& st = model_.settings;
    std::snprintf(buf, sizeof buf, "%g|%d|%g|%d|%d|%s", model_.explode, st.subspace_length,
                  st.sample_distance, static_cast<int>(st.overlap), static_cast<int>(st.integrator),
                  model_.backend.c_str());
    return s + buf;
}

void Viewer::sync_and_render() {
    int w = 1, h = 1;
    glfwGetFramebufferSize(win_, &w, &h);
    if (w < 1 || h < 1 || !scene_) return;
    const bool interacting = drag_button_ >= 0 || wheel_this_frame_ || ImGui::IsAnyItemActive();
    const std::string sig = signature();
    vtkCamera* cam = ren_->GetActiveCamera();
    const bool changed = sig != last_sig_ || cam->GetMTime() != last_cam_mtime_ || w != last_w_ ||
                         h != last_h_ || !rendered_once_;
    if (!last_coarse_) {
        // Chosen when a drag starts: coarse frames cost about full / (factor^2 * step).
        coarse_factor_ = opt_.coarse;
        if (coarse_factor_ == 0) {
            double r = last_full_ms_ / (kCoarseBudgetMs * std::max(1.0f, coarse_step_));
            coarse_factor_ =
                std::clamp(static_cast<int>(std::ceil(std::sqrt(std::max(r, 1.0)))), 1, 4);
        }
    }
    const bool coarse =
        coarse_enabled_ && interacting && (coarse_factor_ > 1 || coarse_step_ > 1.0f);
    if (changed || (last_coarse_ && !coarse)) {
        if (sig != last_sig_) {
            for (size_t i = 0; i < model_.size(); ++i)
                vtk_.update(i, model_.volume(i), model_.tissues[i].visible);
        }
        RenderSettings st = model_.settings;
        int f = coarse ? coarse_factor_ : 1;
        if (coarse) st.sample_distance *= coarse_step_;
        vtk_.settings(st, model_.backend);
        vtk_w_ = std::max(1, w / f), vtk_h_ = std::max(1, h / f);
        rw_->SetSize(vtk_w_, vtk_h_);
        auto t0 = std::chrono::steady_clock::now();
        rw_->Render();
        glFinish();
        last_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                       .count();
        (coarse ? last_coarse_ms_ : last_full_ms_) = last_ms_;
        last_coarse_ = coarse;
        last_sig_ = sig;
        last_cam_mtime_ = cam->GetMTime();
        last_w_ = w, last_h_ = h;
        rendered_once_ = true;
        if (!log_->errors.empty()) {
            error("VTK: " + log_->errors.front());
            log_->errors.clear();
        }
    }
    // VTK's image to the window, scaled up when the frame was coarse.
    rw_->GetState()->vtkglBindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
    rw_->GetState()->vtkglViewport(0, 0, w, h);
    rw_->BlitDisplayFramebuffer(0, 0, 0, vtk_w_, vtk_h_, 0, 0, w, h, GL_COLOR_BUFFER_BIT,
                                vtk_w_ == w ? GL_NEAREST : GL_LINEAR);
    rw_->GetState()->vtkglBindFramebuffer(GL_FRAMEBUFFER, 0);
}

Image Viewer::read_back() {
    int w = 1, h = 1;
    glfwGetFramebufferSize(win_, &w, &h);
    std::vector<unsigned char> px(static_cast<size_t>(w) * h * 4);
    rw_->GetState()->vtkglBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
    glReadBuffer(GL_BACK);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadPixels(0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, px.data());
    Image im(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const unsigned char* s = &px[(static_cast<size_t>(h - 1 - y) * w + x) * 4];
            float* d = im.pixel(x, y);
            for (int c = 0; c < 3; ++c) d[c] = s[c] / 255.0f;
            d[3] = 1.0f;
        }
    return im;
}

void Viewer::take_screenshot(const std::string& path) {
    Image im = read_back();
    const float bg[3] = {0, 0, 0};
    try {
        write_png(im, bg, path);
        note("wrote " + path);
        std::printf("screenshot %s (%dx%d)\n", path.c_str(), im.width, im.height);
    } catch (const std::exception& e) {
        error(e.what());
    }
}

std::string Viewer::free_screenshot_name() const {
    for (int i = 1;; ++i) {
        std::string p = "mvr-view-" + std::to_string(i) + ".png";
        if (!fs::exists(p)) return p;
    }
}

void Viewer::reset_history() {
    panel_committed_ = model_.panel();
    panel_undo_.clear();
    panel_redo_.clear();
    order_.clear();
    redo_order_.clear();
    tf_edits_seen_.assign(model_.tissues.size(), 0);
    for (size_t i = 0; i < model_.tissues.size(); ++i)
        tf_edits_seen_[i] = model_.tissues[i].tf.edits();
}

void Viewer::commit_history() {
    if (tf_group_) return;  // a TF drag is still going on
    PanelState now = model_.panel();
    if (now != panel_committed_) {
        panel_undo_.push_back(panel_committed_);
        if (panel_undo_.size() > TfEditModel::kMaxUndo) panel_undo_.erase(panel_undo_.begin());
        panel_redo_.clear();
        panel_committed_ = now;
        order_.push_back(-1);
        redo_order_.clear();
    }
    for (size_t i = 0; i < model_.tissues.size() && i < tf_edits_seen_.size(); ++i) {
        const long e = model_.tissues[i].tf.edits();
        for (long k = tf_edits_seen_[i]; k < e; ++k) {
            order_.push_back(static_cast<int>(i));
            redo_order_.clear();
        }
        tf_edits_seen_[i] = e;
    }
}

bool Viewer::undo() {
    while (!order_.empty()) {
        const int e = order_.back();
        order_.pop_back();
        if (e < 0) {
            if (panel_undo_.empty()) continue;
            panel_redo_.push_back(model_.panel());
            model_.set_panel(panel_undo_.back());
            panel_undo_.pop_back();
            panel_committed_ = model_.panel();
            redo_order_.push_back(-1);
            return true;
        }
        // A step the TF editor's own Undo has already taken back is skipped.
        if (e < static_cast<int>(model_.tissues.size()) && model_.tissues[e].tf.undo()) {
            redo_order_.push_back(e);
            return true;
        }
    }
    return false;
}

bool Viewer::redo() {
    while (!redo_order_.empty()) {
        const int e = redo_order_.back();
        redo_order_.pop_back();
        if (e < 0) {
            if (panel_redo_.empty()) continue;
            panel_undo_.push_back(model_.panel());
            model_.set_panel(panel_redo_.back());
            panel_redo_.pop_back();
            panel_committed_ = model_.panel();
            order_.push_back(-1);
            return true;
        }
        if (e < static_cast<int>(model_.tissues.size()) && model_.tissues[e].tf.redo()) {
            order_.push_back(e);
            return true;
        }
    }
    return false;
}

void Viewer::save_scene(const std::string& path, bool overwrite) {
    if (!scene_) return;
    try {
        int w = 1, h = 1;
        glfwGetFramebufferSize(win_, &w, &h);
        Camera cam = vtkconv::camera_from_vtk(ren_->GetActiveCamera());
        write_config(path, scene_config_json(*scene_, model_, cam, w, h), overwrite);
        note("saved the scene to " + path + " (mvr render " + path + " -o out.png)");
    } catch (const std::exception& e) {
        error(e.what());
    }
}

// One turn about the camera's view up through the focal point, `frames` full-quality frames
// without the panels, as a Motion-JPEG AVI; the camera and panels come back afterwards.
void Viewer::write_turntable(const std::string& path, int frames, bool overwrite) {
    try {
        int w = 1, h = 1;
        glfwGetFramebufferSize(win_, &w, &h);
        VideoWriter video(path, w, h, 24.0, overwrite);
        vtkCamera* c = ren_->GetActiveCamera();
        vtkNew<vtkCamera> keep;
        keep->DeepCopy(c);
        const bool ui = show_ui_, coarse = coarse_enabled_;
        show_ui_ = false;
        coarse_enabled_ = false;
        grab_ = true;
        for (int k = 0; k < frames; ++k) {
            frame();
            video.add(grabbed_);
            c->Azimuth(360.0 / frames);
            ren_->ResetCameraClippingRange();
        }
        grab_ = false;
        show_ui_ = ui;
        coarse_enabled_ = coarse;
        c->DeepCopy(keep);
        ren_->ResetCameraClippingRange();
        video.finish();
        note("wrote " + path + " (" + std::to_string(frames) + " frames, " + std::to_string(w) +
             "x" + std::to_string(h) + ")");
        std::printf("turntable %s (%d frames, %dx%d)\n", path.c_str(), frames, w, h);
    } catch (const std::exception& e) {
        grab_ = false;
        error(e.what());
    }
}

void Viewer::estimate_error() {
    // The current settings against the reference (finer step, double precision, exact TF) on
    // a small image of the current view.
    try {
        Camera cam = vtkconv::camera_from_vtk(ren_->GetActiveCamera());
        RenderSettings st = model_.settings;
        int w = 1, h = 1;
        glfwGetFramebufferSize(win_, &w, &h);
        st.width = 160;
        st.height = std::max(16, 160 * h / std::max(w, 1));
        auto vols = model_.visible_volumes();
        auto t0 = std::chrono::steady_clock::now();
        Image a = render_cpu(vols, cam, st);
        Image ref = render_reference(vols, cam, st, ReferenceSettings{4, false});
        double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        ImageError e = image_error(a, ref);
        char buf[200];
        std::snprintf(buf, sizeof buf,
                      "RMSE %.4f, max %.3f against the reference (%dx%d, step/4; %.1f s)", e.rmse,
                      e.max_abs, st.width, st.height, s);
        error_estimate_ = buf;
    } catch (const std::exception& e) {
        error(e.what());
    }
}

void Viewer::frame() {
    glfwPollEvents();
    ImGui_ImplOpenGL3_NewFrame();
    ImGui_ImplGlfw_NewFrame();
    apply_replay();
    ImGuiIO& io = ImGui::GetIO();
    const std::string mod = io.KeyCtrl ? "ctrl" : io.KeyShift ? "shift" : "";
    if (record_.is_open() &&
        (io.MousePos.x != rec_x_ || io.MousePos.y != rec_y_ || mod != rec_mod_ ||
         (io.MouseDown[0] | io.MouseDown[1] << 1 | io.MouseDown[2] << 2) != rec_buttons_)) {
        rec_x_ = io.MousePos.x, rec_y_ = io.MousePos.y;
        rec_buttons_ = io.MouseDown[0] | io.MouseDown[1] << 1 | io.MouseDown[2] << 2;
        rec_mod_ = mod;
        if (std::isfinite(rec_x_) && rec_x_ > -1e6)
            record_ << frame_ << " mouse " << rec_x_ << ' ' << rec_y_ << ' ' << rec_buttons_
                    << (mod.empty() ? "" : " " + mod) << "\n";
    }
    if (record_.is_open() && io.MouseWheel != 0)
        record_ << frame_ << " wheel " << io.MouseWheel << "\n";
    ImGui::NewFrame();
    camera_input();
    key_input();
    if (show_ui_) panels();
    if (show_ui_) orientation_marker();
    if (tf_group_ && !ImGui::IsAnyItemActive()) {
        for (auto& t : model_.tissues) t.tf.end();
        tf_group_ = false;
    }
    if (!ImGui::IsAnyItemActive()) commit_history();
    ImGui::Render();
    sync_and_render();
    ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
    if (!pending_screenshot_.empty()) {
        take_screenshot(pending_screenshot_);
        pending_screenshot_.clear();
    }
    if (grab_) {
        auto g0 = std::chrono::steady_clock::now();
        grabbed_ = read_back();
        grab_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - g0)
                       .count();
    }
    glfwSwapBuffers(win_);
    ++frame_;
}

namespace {

double percentile(std::vector<double> v, double p) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    double r = p / 100.0 * (v.size() - 1);
    size_t i = static_cast<size_t>(r);
    double f = r - i;
    return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

}  // namespace

// A recorded drag on the scene: 40 frames of a left-button drag (4 px a frame, the camera
// turning 1.6 degrees a frame), then the release. Reports the frame times during the drag,
// the time from the release to the full-quality frame, and each coarse frame's error against
// the full-quality frame of the same camera (the window's 8-bit pixels, linear RGB).
int Viewer::run_bench() {
    using clock = std::chrono::steady_clock;
    auto ms = [](clock::time_point a, clock::time_point b) {
        return std::chrono::duration<double, std::milli>(b - a).count();
    };
    int w = 1, h = 1;
    glfwGetFramebufferSize(win_, &w, &h);
    for (int i = 0; i < 3; ++i) frame();  // warm-up: tables, first full frame
    const double full_before = last_full_ms_;
    const int steps = 40;
    const int x0 = w / 2 - 2 * steps, y0 = h / 2;
    replay_mouse_ = true;
    replay_x_ = x0, replay_y_ = y0, replay_buttons_ = 0;
    frame();
    replay_buttons_ = 1;
    frame();
    std::vector<double> render_ms, frame_ms;
    std::vector<std::array<double, 9>> cams;
    std::vector<Image> coarse;
    int coarse_frames = 0, drag_factor = 1;
    grab_ = true;
    for (int k = 1; k <= steps; ++k) {
        replay_x_ = x0 + 4 * k;
        auto t0 = clock::now();
        frame();
        frame_ms.push_back(ms(t0, clock::now()) - grab_ms_);
        render_ms.push_back(last_ms_);
        coarse_frames += last_coarse_ ? 1 : 0;
        if (k == 1) drag_factor = coarse_factor_;
        vtkCamera* c = ren_->GetActiveCamera();
        std::array<double, 9> pose;
        c->GetPosition(pose.data());
        c->GetFocalPoint(pose.data() + 3);
        c->GetViewUp(pose.data() + 6);
        cams.push_back(pose);
        coarse.push_back(grabbed_);
    }
    replay_buttons_ = 0;
    auto t_release = clock::now();
    int refine_frames = 0;
    do {
        frame();
        ++refine_frames;
    } while (last_coarse_ && refine_frames < 10);
    const double to_full = ms(t_release, clock::now());
    // Each coarse frame against the full-quality frame of its camera.
    coarse_enabled_ = false;
    std::vector<double> rmse, maxabs;
    for (size_t k = 0; k < cams.size(); ++k) {
        vtkCamera* c = ren_->GetActiveCamera();
        c->SetPosition(cams[k].data());
        c->SetFocalPoint(cams[k].data() + 3);
        c->SetViewUp(cams[k].data() + 6);
        ren_->ResetCameraClippingRange();
        frame();
        ImageError e = image_error(coarse[k], grabbed_);
        rmse.push_back(e.rmse);
        maxabs.push_back(e.max_abs);
    }
    grab_ = false;
    char buf[1600];
    std::snprintf(
        buf, sizeof buf,
        "mvr view --bench: %s, %dx%d window, backend %s, coarse: image /%d (%s), step x%.1f\n"
        "  full-quality frame before the drag: %.1f ms (render)\n"
        "  drag, %d frames (%d coarse): render p50 %.1f ms, p95 %.1f ms; whole frame "
        "(render, blit, panels, swap) p50 %.1f ms, p95 %.1f ms\n"
        "  release -> full-quality frame on screen: %.1f ms (%d frame(s))\n"
        "  coarse frames against full quality (linear RGB of the window): RMSE mean %.4f, "
        "max %.4f; largest pixel difference %.3f\n",
        scene_path_.c_str(), w, h, model_.backend.c_str(), drag_factor,
        opt_.coarse == 0 ? "auto" : "--coarse", coarse_step_, full_before, steps, coarse_frames,
        percentile(render_ms, 50), percentile(render_ms, 95), percentile(frame_ms, 50),
        percentile(frame_ms, 95), to_full, refine_frames,
        rmse.empty() ? 0.0 : std::accumulate(rmse.begin(), rmse.end(), 0.0) / rmse.size(),
        rmse.empty() ? 0.0 : *std::max_element(rmse.begin(), rmse.end()),
        maxabs.empty() ? 0.0 : *std::max_element(maxabs.begin(), maxabs.end()));
    std::fputs(buf, stdout);
    if (!opt_.bench_out.empty()) {
        std::ofstream f(opt_.bench_out);
        f << buf;
        if (!f) {
            std::fprintf(stderr, "mvr view: error: %s: cannot write\n", opt_.bench_out.c_str());
            return 1;
        }
    }
    return 0;
}

int Viewer::run() {
    if (!open_window()) return 1;
    if (!opt_.replay.empty()) {
        try {
            replay_ = load_replay(opt_.replay);
            // The replay owns the pointer from the first frame: until its first mouse line
            // there is none, not the real one (where another window left it, read only while
            // this window has the focus: which window has it depends on what else runs).
            if (!replay_.empty()) {
                replay_mouse_ = true;
                replay_x_ = replay_y_ = -FLT_MAX;
            }
        } catch (const std::exception& e) {
            std::fprintf(stderr, "mvr view: error: %s\n", e.what());
            return 1;
        }
    }
    if (!opt_.record.empty()) {
        record_.open(opt_.record);
        if (!record_) {
            std::fprintf(stderr, "mvr view: error: %s: cannot write\n", opt_.record.c_str());
            return 1;
        }
        record_ << "# mvr view --record: FRAME mouse X Y BUTTONS | wheel DY | key NAME\n";
    }
    open_scene(opt_.scene, true);
    if (!scene_) return 1;
    show_ui_ = !opt_.no_ui;
    if (opt_.bench) return run_bench();
    if (!opt_.turntable.empty()) {
        for (int k = 0; k < 2; ++k) frame();
        write_turntable(opt_.turntable, opt_.turntable_frames, opt_.force);
        return error_.empty() ? 0 : 1;
    }
    while (!glfwWindowShouldClose(win_) && !quit_) {
        frame();
        if (turntable_request_) {
            turntable_request_ = false;
            for (int i = 1;; ++i) {
                std::string p = "mvr-view-turntable-" + std::to_string(i) + ".avi";
                if (!fs::exists(p)) {
                    write_turntable(p, 72, false);
                    break;
                }
            }
        }
        const bool replay_done = replay_next_ >= replay_.size();
        if (opt_.frames > 0 && frame_ >= opt_.frames && replay_done && !last_coarse_ &&
            pending_screenshot_.empty())
            break;
        if (opt_.frames < 0 && replay_done && drag_button_ < 0 && !last_coarse_)
            glfwWaitEventsTimeout(0.05);  // idle: no busy loop
    }
    // Leaving (frame count reached, q, or the window closed): the last picture at full
    // quality, drawn and read back before the swap; then the scene, when asked for.
    if (!opt_.screenshot.empty()) {
        for (int k = 0; k < 3 && last_coarse_; ++k) frame();
        pending_screenshot_ = opt_.screenshot;
        frame();
    }
    if (!opt_.save_on_exit.empty()) save_scene(opt_.save_on_exit, opt_.force);
    // For scripted sessions: what the mapper did (a TF edit must not compile a program).
    vtkMvrSubspaceMapper* m = vtk_.mapper();
    std::printf("frames %d, backend %s, GL programs compiled %d, GL table uploads %d\n", frame_,
                model_.backend.c_str(), m ? m->GetNumberOfShaderCompiles() : 0,
                m ? m->GetNumberOfTableUploads() : 0);
    return 0;
}

}  // namespace mvr::viewer

namespace mvr {

int cmd_view(int argc, char** argv) {
    try {
        viewer::Options o = viewer::parse_options(argc, argv);
        viewer::Viewer v(o);
        return v.run();
    } catch (const Error& e) {
        std::fprintf(stderr, "mvr view: error: %s\n", e.what());
        return 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "mvr view: internal error: %s\n", e.what());
        return 3;
    }
}

}  // namespace mvr
