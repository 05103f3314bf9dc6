add_subdirectory(sar)
add_subdirectory(tools)
