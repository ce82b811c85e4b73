add_subdirectory(scene)
add_subdirectory(bench)
add_subdirectory(cli)
