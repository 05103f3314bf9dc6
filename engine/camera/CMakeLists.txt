sar_add_library(NAME camera
  SRCS src/pinhole.cc src/gl_projection.cc src/calibration_file.cc src/depth_correction.cc
  PUBLIC_LINK_LIBS sar::core
  PRIVATE_LINK_LIBS opencv_core)

sar_add_test(NAME camera/pinhole_test SRCS src/pinhole_test.cc
  LINK_LIBS sar::camera opencv_core opencv_calib3d)
sar_add_test(NAME camera/gl_projection_test SRCS src/gl_projection_test.cc
  LINK_LIBS sar::camera opencv_core opencv_calib3d)
sar_add_test(NAME camera/calibration_file_test SRCS src/calibration_file_test.cc
  LINK_LIBS sar::camera opencv_core)
