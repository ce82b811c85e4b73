# The viewer (`mvr view`): the editor model (no VTK, no ImGui; unit tested) and the GLFW +
# Dear ImGui + VTK window around it.
find_package(PkgConfig REQUIRED)
pkg_check_modules(MVR_IMGUI REQUIRED IMPORTED_TARGET imgui)
pkg_check_modules(MVR_GLFW REQUIRED IMPORTED_TARGET glfw3)

add_library(mvr_viewer_model STATIC tf_edit.cpp histogram.cpp view_model.cpp replay.cpp video.cpp)
target_link_libraries(mvr_viewer_model PUBLIC mvr_tf mvr_core mvr_base PRIVATE ${OpenCV_LIBS})
# Turntable videos need OpenCV's videoio (libopencv-videoio-dev); without it `--turntable` says so.
find_library(OpenCV_videoio_LIB opencv_videoio)
find_path(OpenCV_videoio_INCLUDE opencv2/videoio.hpp PATH_SUFFIXES opencv4)
if(OpenCV_videoio_LIB AND OpenCV_videoio_INCLUDE)
  target_link_libraries(mvr_viewer_model PUBLIC ${OpenCV_videoio_LIB} ${OpenCV_LIBS})
  target_include_directories(mvr_viewer_model PUBLIC ${OpenCV_videoio_INCLUDE})
  target_compile_definitions(mvr_viewer_model PUBLIC MVR_HAVE_VIDEOIO=1)
else()
  message(STATUS "mvr view: no OpenCV videoio, turntable videos disabled")
endif()

add_library(mvr_viewer STATIC viewer.cpp scene_bridge.cpp)
target_link_libraries(mvr_viewer PUBLIC mvr_viewer_model mvr_scene mvr_vtk
                      PRIVATE PkgConfig::MVR_IMGUI PkgConfig::MVR_GLFW)
# mvr's own transfer functions (mvr-muscle, ...) are compiled into ui/scene's generated header.
target_include_directories(mvr_viewer PRIVATE ${PROJECT_BINARY_DIR}/ui/scene/generated)
add_dependencies(mvr_viewer mvr_scene)
vtk_module_autoinit(TARGETS mvr_viewer MODULES ${VTK_LIBRARIES})
