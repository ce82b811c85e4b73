# mvr_scene: scene configs (JSON) -> Scene -> RenderPlan. No VTK.
file(GLOB MVR_SCENE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(MVR_SCENE_SOURCES)
  add_library(mvr_scene STATIC ${MVR_SCENE_SOURCES})
  target_link_libraries(mvr_scene PUBLIC mvr_loaders mvr_core mvr_tf mvr_base PRIVATE ${OpenCV_LIBS})
endif()

# The embedded default scene is sample_configs/default.json, compiled in.
set(MVR_DEFAULT_SCENE ${PROJECT_SOURCE_DIR}/sample_configs/default.json)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${MVR_DEFAULT_SCENE})
file(READ ${MVR_DEFAULT_SCENE} MVR_DEFAULT_SCENE_TEXT)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/generated/ui/scene/default_scene_json.h.in
  "// Generated from sample_configs/default.json by ui/scene/CMakeLists.txt.\n#pragma once\nnamespace mvr {\ninline constexpr const char* kDefaultSceneJson = R\"MVRJSON(@MVR_DEFAULT_SCENE_TEXT@)MVRJSON\";\n}\n")
configure_file(${CMAKE_CURRENT_BINARY_DIR}/generated/ui/scene/default_scene_json.h.in
  ${CMAKE_CURRENT_BINARY_DIR}/generated/ui/scene/default_scene_json.h @ONLY)
if(TARGET mvr_scene)
  target_include_directories(mvr_scene PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
endif()
