# mvr_loaders: file formats -> Grid, label descriptions, label-map resampling, the phantom.
# VTK is used only privately, for .vti (vtkXMLImageDataReader/Writer).
file(GLOB MVR_LOADER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(mvr_loaders STATIC ${MVR_LOADER_SOURCES})
target_link_libraries(mvr_loaders
  PUBLIC mvr_phantom mvr_core mvr_base
  PRIVATE ${OpenCV_LIBS} ZLIB::ZLIB VTK::IOXML VTK::CommonDataModel VTK::CommonCore mvr_dicom)
add_subdirectory(phantom)
add_subdirectory(dicom)
