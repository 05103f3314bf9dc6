sar_add_library(NAME devices
  SRCS src/devices.cc src/twin_calibration.cc
  PUBLIC_LINK_LIBS sar::rig sar::sensing sar::assets
  PRIVATE_LINK_LIBS sar::sim sar::gfx sar::calib)

sar_add_test(NAME devices/devices_test SRCS src/devices_test.cc LINK_LIBS sar::devices sar::sim LABELS gl)
