add_executable(sar main.cc cmd_render.cc cmd_sim.cc cmd_calibrate.cc cmd_author.cc cmd_teach.cc cmd_track.cc cmd_outline.cc cmd_scan.cc cmd_report.cc cmd_rig.cc stop_signals.cc)
target_link_libraries(sar PRIVATE sar::author sar::recon sar::tracking sar::session sar::devices sar::rig sar::lesson sar::scene sar::camera sar::sim sar::calib CLI11::CLI11 opencv_core opencv_imgproc opencv_imgcodecs)
target_compile_options(sar PRIVATE ${SAR_WARNINGS})
target_compile_definitions(sar PRIVATE SAR_VERSION="${PROJECT_VERSION}" SAR_CONTENT_DIR="${PROJECT_SOURCE_DIR}/content")
