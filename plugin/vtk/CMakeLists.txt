# mvr_vtk: the VTK adapter (vtkMvrSubspaceMapper and conversions) and its GLSL backend
# (gl/, shaders/). Links VTK; the core does not.
file(GLOB MVR_VTK_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/gl/*.cpp)

# The GLSL templates, embedded at build time as raw string literals (shaders/embed.cmake).
file(GLOB MVR_SHADER_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.glsl)
list(SORT MVR_SHADER_FILES)
# Passed as one argument, "|"-separated (a ";" list would be split into several).
string(REPLACE ";" "|" MVR_SHADER_FILE_ARG "${MVR_SHADER_FILES}")
set(MVR_SHADER_HEADER ${CMAKE_CURRENT_BINARY_DIR}/generated/mvr_shader_files.h)
add_custom_command(
  OUTPUT ${MVR_SHADER_HEADER}
  COMMAND ${CMAKE_COMMAND} -DOUT=${MVR_SHADER_HEADER} "-DFILES=${MVR_SHADER_FILE_ARG}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/shaders/embed.cmake
  DEPENDS ${MVR_SHADER_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/shaders/embed.cmake
  COMMENT "Embedding GLSL templates"
  VERBATIM)

add_library(mvr_vtk STATIC ${MVR_VTK_SOURCES} ${MVR_SHADER_HEADER})
add_library(mvr::vtk ALIAS mvr_vtk)
target_include_directories(mvr_vtk PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
find_package(OpenGL REQUIRED)
# X11: the GL backend asks the X server before VTK would abort on a missing display.
find_package(X11 REQUIRED)
target_link_libraries(mvr_vtk PUBLIC mvr_core ${VTK_LIBRARIES} OpenGL::GL PRIVATE X11::X11)
vtk_module_autoinit(TARGETS mvr_vtk MODULES ${VTK_LIBRARIES})

add_executable(mvr_multivolume_example examples/multivolume_example.cpp)
target_link_libraries(mvr_multivolume_example PRIVATE mvr_vtk)
vtk_module_autoinit(TARGETS mvr_multivolume_example MODULES ${VTK_LIBRARIES})
set_target_properties(mvr_multivolume_example PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
