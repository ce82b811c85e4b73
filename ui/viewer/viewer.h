// `mvr view [SCENE]`: one GLFW window; VTK renders the scene's volumes into its OpenGL context
// through vtkMvrSubspaceMapper, Dear ImGui draws the panels on top (docs/viewer.md).
#pragma once

namespace mvr {

// argv[1] is "view". Returns the process exit code; errors are reported, never thrown.
int cmd_view(int argc, char** argv);

}  // namespace mvr
