include(GoogleTest)

# Real files shipped by Debian packages (installed by scripts/install_deps.sh).
set(MVR_ITK_DATA "/usr/share/doc/insighttoolkit5-examples/examples/Data")
set(MVR_NIBABEL_DATA "/usr/lib/python3/dist-packages/nibabel/tests/data")

add_library(mvr_testing INTERFACE)
target_link_libraries(mvr_testing INTERFACE mvr_base mvr_tf mvr_core mvr_phantom mvr_loaders mvr_dicom
                      mvr_scene mvr_vtk mvr_bench)
if(TARGET mvr_viewer_model)  # MVR_BUILD_VIEWER
  target_link_libraries(mvr_testing INTERFACE mvr_viewer_model)
endif()

# One test executable per area: tests/<area>/*_test.cpp.
set(MVR_TEST_AREAS base tf core loaders dicom phantom scene vtk cli bench gl stability)
if(TARGET mvr_viewer_model)
  list(APPEND MVR_TEST_AREAS viewer)
endif()
foreach(area ${MVR_TEST_AREAS})
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/*_test.cpp)
  if(NOT srcs)
    continue()
  endif()
  add_executable(test_${area} ${srcs} ${CMAKE_CURRENT_SOURCE_DIR}/test_util.cpp)
  target_link_libraries(test_${area} PRIVATE mvr_testing GTest::gtest GTest::gtest_main)
  target_compile_definitions(test_${area} PRIVATE
    MVR_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    MVR_BINARY_DIR="${PROJECT_BINARY_DIR}"
    MVR_ITK_DATA="${MVR_ITK_DATA}"
    MVR_NIBABEL_DATA="${MVR_NIBABEL_DATA}")
  gtest_discover_tests(test_${area} DISCOVERY_MODE PRE_TEST
    WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR} PROPERTIES LABELS ${area} TIMEOUT 900)
endforeach()

add_dependencies(test_cli mvr)
if(TARGET test_viewer)
  add_dependencies(test_viewer mvr)
endif()

# The installed package: a VTK application outside the tree builds with find_package(mvr)
# and renders (tests/install/find_package_test.sh).
# (Not in the sanitizer build: its libraries need the sanitizer runtime, which an application
# built against the package does not link.)
if(NOT MVR_SANITIZE)
  add_test(NAME Install.FindPackageAppBuildsAndRenders
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install/find_package_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
  set_tests_properties(Install.FindPackageAppBuildsAndRenders PROPERTIES LABELS install TIMEOUT 600)
endif()
