# A VTK application outside mvr's tree that links the installed mvr package: configure with
#   cmake -S examples/find_package -B /tmp/app -DCMAKE_PREFIX_PATH=<mvr's install prefix>
cmake_minimum_required(VERSION 3.20)
project(mvr_find_package_example C CXX)  # C too: Debian's VTK config wants MPI::MPI_C
set(CMAKE_CXX_STANDARD 17)

find_package(mvr REQUIRED)  # finds VTK, OpenGL and X11 for you

add_executable(mvr_app app.cpp)
target_link_libraries(mvr_app PRIVATE mvr::vtk)
vtk_module_autoinit(TARGETS mvr_app MODULES ${VTK_LIBRARIES})
