// `mvr render` with the GL backend: the scene's volumes handed to vtkMvrSubspaceMapper as they
// are (SetVolumes, with every render setting: nothing goes through VTK objects), in an
// off-screen VTK render window (X only on Debian: under xvfb-run without a display), the
// window's pixels read back and written like the CPU path's image.
#pragma once

#include <string>

#include "plugin/core/image.h"
#include "ui/scene/scene.h"

namespace mvr::cli {

// The backend to use for a requested "cpu", "gl" or "auto": returns "cpu" or "gl". "gl"
// without a usable X display fails (mvr::Error) saying what is missing; "auto" then returns
// "cpu" and puts the reason into `note` (for stderr). "auto" with X asks the OpenGL renderer
// (gl_info.h): a software rasterizer such as Mesa's llvmpipe gives "cpu", a GPU "gl".
// `reason` (optional) says which was chosen and why, for --stats and `mvr plan`. Fails for
// any other name.
std::string choose_backend(const std::string& requested, std::string* note,
                           std::string* reason = nullptr);

// Renders the scene through the mapper's GL backend, same camera and background as the CPU
// path: an opaque linear image (alpha 1), row 0 at the top. `stats` (optional) gets timings
// of a first frame (program build, uploads) and a second one. Fails (mvr::Error) with VTK's
// message when VTK logged an error (VTK reports shader errors only in its log).
Image render_scene_gl(const Scene& scene, std::string* stats = nullptr);

}  // namespace mvr::cli
