add_executable(sar main.cc cmd_render.cc cmd_sim.cc cmd_calibrate.cc cmd_author.cc cmd_teach.cc cmd_track.cc cmd_outline.cc cmd_scan.cc mesh_picture.cc)
target_link_libraries(sar PRIVATE sar::recon sar::tracking sar::session sar::devices sar::rig sar::lesson sar::scene sar::camera sar::sim sar::calib CLI11::CLI11 opencv_core opencv_imgproc opencv_imgcodecs)
target_compile_options(sar PRIVATE ${SAR_WARNINGS})
target_compile_definitions(sar PRIVATE SAR_VERSION="${PROJECT_VERSION}" SAR_CONTENT_DIR="${PROJECT_SOURCE_DIR}/content")

# Makes the demo content (meshes and the demo projector calibration) in content/demo/.
add_executable(make_demo_content make_demo_content.cc)
target_link_libraries(make_demo_content PRIVATE sar::camera sar::assets sar::scene CLI11::CLI11 opencv_core opencv_imgproc opencv_videoio)
target_compile_options(make_demo_content PRIVATE ${SAR_WARNINGS})
