# Gray-code projector-camera calibration.
sar_add_library(NAME calib
  SRCS src/graycode.cc src/calibrate.cc src/capture_io.cc src/validate.cc src/register_depth.cc
  PUBLIC_LINK_LIBS sar::core sar::camera sar::assets sar::scene sar::sensing
  PRIVATE_LINK_LIBS opencv_core opencv_imgproc opencv_calib3d opencv_imgcodecs)

sar_add_test(NAME calib/graycode_test SRCS src/graycode_test.cc LINK_LIBS sar::calib)
sar_add_test(NAME calib/calibration_test SRCS src/calibration_test.cc LINK_LIBS sar::calib sar::sim LABELS gl)
