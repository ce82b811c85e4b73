cmake_minimum_required(VERSION 3.20)
# C is needed too: Debian's VTK config wants MPI::MPI_C (see shared/PLATFORM.md).
project(mvr VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
include(GNUInstallDirs)  # before the libraries: their installed include path uses it

option(MVR_BUILD_TESTS "Build the tests" ON)
option(MVR_BUILD_VIEWER "Build the GLFW + Dear ImGui viewer" ON)

set(MVR_VTK_COMPONENTS
  CommonCore CommonDataModel CommonMath CommonExecutionModel CommonSystem
  RenderingCore RenderingOpenGL2 RenderingVolume RenderingVolumeOpenGL2
  InteractionStyle IOXML IOImage FiltersSources RenderingUI)
find_package(VTK 9.1 REQUIRED COMPONENTS ${MVR_VTK_COMPONENTS})
# Debian's OpenCV CMake config ships only with the huge libopencv-dev; the three -dev
# packages we need give headers and libraries, found directly.
find_path(OpenCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4 REQUIRED)
set(OpenCV_LIBS)
foreach(m core imgproc imgcodecs)
  find_library(OpenCV_${m}_LIB opencv_${m} REQUIRED)
  list(APPEND OpenCV_LIBS ${OpenCV_${m}_LIB})
endforeach()
add_library(mvr_opencv INTERFACE)
target_include_directories(mvr_opencv INTERFACE ${OpenCV_INCLUDE_DIR})
target_link_libraries(mvr_opencv INTERFACE ${OpenCV_LIBS})
set(OpenCV_LIBS mvr_opencv)
find_package(ZLIB REQUIRED)
find_package(Threads REQUIRED)

add_compile_options(-Wall -Wextra -Wno-unused-parameter)

# Every include is written from the repository root: "plugin/core/grid.h".
include_directories(${PROJECT_SOURCE_DIR})

add_subdirectory(plugin)
add_subdirectory(transfer_functions)
add_subdirectory(loaders)
add_subdirectory(ui)

include(cmake/install.cmake)

if(MVR_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
