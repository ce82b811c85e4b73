# mvr_bench: the benchmark (mvr's backends against VTK's multi-volume mapper) and its plots.
add_library(mvr_bench STATIC bench.cpp error_vs_time.cpp measure.cpp plot.cpp scene_bench.cpp vtk_rig.cpp work_precision.cpp)
target_link_libraries(mvr_bench PUBLIC mvr_scene mvr_vtk PRIVATE ${OpenCV_LIBS})
