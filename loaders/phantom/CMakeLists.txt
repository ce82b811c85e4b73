# mvr_phantom: the embedded default scene (a generated pelvis-and-thighs CT with labels).
add_library(mvr_phantom STATIC phantom.cpp)
target_link_libraries(mvr_phantom PUBLIC mvr_core mvr_base Threads::Threads)
