# Install and export: a VTK application links the mapper with
#   find_package(mvr REQUIRED)   # with CMAKE_PREFIX_PATH at the install prefix
#   target_link_libraries(app PRIVATE mvr::vtk)
#   vtk_module_autoinit(TARGETS app MODULES ${VTK_LIBRARIES})
# The package holds the renderer: mvr::base (errors, math, JSON), mvr::tf (transfer
# functions), mvr::core (the CPU ray caster, no VTK) and mvr::vtk (vtkMvrSubspaceMapper with
# its GL backend); headers under include/mvr, included as from the source tree
# ("plugin/vtk/vtkMvrSubspaceMapper.h"). The loaders, the scene configs and the mvr command
# stay in the tree (the command is installed as a program). examples/find_package/ is built
# against the installed package by a test (tests/install/).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(MVR_INSTALL_INCLUDEDIR ${CMAKE_INSTALL_INCLUDEDIR}/mvr)
set(MVR_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/mvr)

# The package's libraries with their exported names (mvr::<name>).
set(MVR_PACKAGE_TARGETS mvr_base:base mvr_tf:tf mvr_core:core mvr_vtk:vtk)
set(MVR_PACKAGE_LIBS)
foreach(entry ${MVR_PACKAGE_TARGETS})
  string(REPLACE ":" ";" pair ${entry})
  list(GET pair 0 target)
  list(GET pair 1 name)
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${name})
  list(APPEND MVR_PACKAGE_LIBS ${target})
endforeach()

install(TARGETS ${MVR_PACKAGE_LIBS} EXPORT mvrTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${MVR_INSTALL_INCLUDEDIR})
install(TARGETS mvr RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
foreach(dir plugin/base plugin/core plugin/vtk transfer_functions)  # plugin/vtk with gl/
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${dir}/ DESTINATION ${MVR_INSTALL_INCLUDEDIR}/${dir}
          FILES_MATCHING PATTERN "*.h" PATTERN "*_internal.h" EXCLUDE PATTERN "*_impl.h" EXCLUDE
          PATTERN "examples" EXCLUDE PATTERN "shaders" EXCLUDE)
endforeach()
install(EXPORT mvrTargets NAMESPACE mvr:: DESTINATION ${MVR_INSTALL_CMAKEDIR})

set(MVR_VTK_COMPONENTS_FOR_CONFIG "${MVR_VTK_COMPONENTS}")
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/mvrConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/cmake/mvrConfig.cmake
                              INSTALL_DESTINATION ${MVR_INSTALL_CMAKEDIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/cmake/mvrConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/cmake/mvrConfig.cmake ${PROJECT_BINARY_DIR}/cmake/mvrConfigVersion.cmake
        DESTINATION ${MVR_INSTALL_CMAKEDIR})
