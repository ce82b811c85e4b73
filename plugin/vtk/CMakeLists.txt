# mvr_vtk: the VTK adapter (vtkMvrSubspaceMapper and conversions). Links VTK; the core does not.
file(GLOB MVR_VTK_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(MVR_VTK_SOURCES)
  add_library(mvr_vtk STATIC ${MVR_VTK_SOURCES})
  target_link_libraries(mvr_vtk PUBLIC mvr_core ${VTK_LIBRARIES})
  vtk_module_autoinit(TARGETS mvr_vtk MODULES ${VTK_LIBRARIES})
endif()
