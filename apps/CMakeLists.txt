add_subdirectory(sar)
