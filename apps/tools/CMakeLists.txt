# Developer tools, not shipped in the sar program.

# Makes the demo content (meshes and the demo projector calibration) in content/demo/.
add_executable(make_demo_content make_demo_content.cc)
target_link_libraries(make_demo_content PRIVATE sar::camera sar::assets sar::scene CLI11::CLI11 opencv_core opencv_imgproc opencv_videoio)
target_compile_options(make_demo_content PRIVATE ${SAR_WARNINGS})
