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

# Sanitizer build (scripts/test_sanitizers.sh): -DMVR_SANITIZE=address,undefined instruments
# every target; UB aborts the test that meets it. The SIMD kernel's units are compiled without
# ASan's use-after-scope checks (plugin/CMakeLists.txt): with them one unit took 284 s for one
# Highway target, without 18 s.
set(MVR_SANITIZE "" CACHE STRING "Sanitizers for every target, e.g. address,undefined")
if(MVR_SANITIZE)
  add_compile_options(-fsanitize=${MVR_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer -g1)
  add_link_options(-fsanitize=${MVR_SANITIZE})
endif()

# Every include is written from the repository root: "plugin/core/grid.h".
include_directories(${PROJECT_SOURCE_DIR})

add_subdirectory(plugin)
add_subdirectory(transfer_functions)
add_subdirectory(loaders)
add_subdirectory(ui)

include(cmake/install.cmake)
# libFuzzer targets (tests/fuzz, scripts/fuzz.sh): configure with clang-14 and
# -DMVR_BUILD_FUZZERS=ON -DMVR_SANITIZE=fuzzer-no-link,address,undefined.
option(MVR_BUILD_FUZZERS "Build the libFuzzer targets (clang)" OFF)
if(MVR_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()

if(MVR_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
