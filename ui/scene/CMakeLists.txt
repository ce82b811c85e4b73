# mvr_scene: scene configs (JSON) -> Scene -> RenderPlan. No VTK.
file(GLOB MVR_SCENE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(MVR_SCENE_SOURCES)
  add_library(mvr_scene STATIC ${MVR_SCENE_SOURCES})
  target_link_libraries(mvr_scene PUBLIC mvr_loaders mvr_core mvr_tf mvr_base PRIVATE ${OpenCV_LIBS})
endif()
