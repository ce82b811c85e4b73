# mvr_base: errors, math, JSON. No VTK.
add_library(mvr_base STATIC base/error.cpp base/math.cpp base/json.cpp)
# Includes are written from the repository root ("plugin/core/grid.h"), in the tree and in
# the installed package (include/mvr): every library that links mvr_base gets that root.
target_include_directories(mvr_base PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/mvr>)
add_library(mvr::base ALIAS mvr_base)

# mvr_core: the ray caster. It must not see VTK: it links only mvr_tf and mvr_base, and the
# check below fails the build if a VTK include slips in.
file(GLOB MVR_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/*.cpp)
add_library(mvr_core STATIC ${MVR_CORE_SOURCES})
# Highway: SIMD with run-time dispatch (kernel_simd.cpp is compiled once per instruction set).
find_path(HWY_INCLUDE_DIR hwy/highway.h REQUIRED)
find_library(HWY_LIBRARY hwy REQUIRED)
find_library(HWY_CONTRIB_LIBRARY hwy_contrib REQUIRED)
target_include_directories(mvr_core PRIVATE ${HWY_INCLUDE_DIR})
target_link_libraries(mvr_core PUBLIC mvr_tf mvr_base Threads::Threads PRIVATE ${HWY_LIBRARY} ${HWY_CONTRIB_LIBRARY})
add_library(mvr::core ALIAS mvr_core)
if(MVR_BUILD_FUZZERS)
  # The fuzz targets read files and never render: the kernel is linked but not run there, so
  # it is built without instrumentation (the sanitizer stage of CI covers it).
  set_source_files_properties(core/kernel_simd.cpp core/kernel_simd_packet.cpp core/kernel_simd_queue.cpp
    PROPERTIES COMPILE_OPTIONS -fno-sanitize=all)
elseif(MVR_SANITIZE MATCHES "address")
  # The vector path's always-inlined helpers make ASan's use-after-scope instrumentation
  # superlinear (kernel_simd.cpp: 284 s instead of 18 s for one target); everything else
  # ASan checks (heap, stack and global overflows, use after free, leaks) stays on.
  set_source_files_properties(core/kernel_simd.cpp core/kernel_simd_packet.cpp core/kernel_simd_queue.cpp
    PROPERTIES COMPILE_OPTIONS -fno-sanitize-address-use-after-scope)
endif()

add_subdirectory(vtk)
