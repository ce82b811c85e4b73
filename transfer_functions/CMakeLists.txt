# mvr_tf: transfer-function model, numerical model, presets and file formats. No VTK.
file(GLOB MVR_TF_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(mvr_tf STATIC ${MVR_TF_SOURCES})
find_package(Threads REQUIRED)
target_link_libraries(mvr_tf PUBLIC mvr_base Threads::Threads)
add_library(mvr::tf ALIAS mvr_tf)
