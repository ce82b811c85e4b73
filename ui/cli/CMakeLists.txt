file(GLOB MVR_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(mvr ${MVR_CLI_SOURCES})
target_link_libraries(mvr PRIVATE mvr_scene mvr_bench mvr_vtk)
if(TARGET mvr_viewer)  # MVR_BUILD_VIEWER
  target_link_libraries(mvr PRIVATE mvr_viewer)
  target_compile_definitions(mvr PRIVATE MVR_HAVE_VIEWER=1)
endif()
vtk_module_autoinit(TARGETS mvr MODULES ${VTK_LIBRARIES})
set_target_properties(mvr PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
