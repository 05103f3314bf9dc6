sar_add_library(NAME sim
  SRCS src/simulator.cc src/twin.cc src/scan_path.cc
  PUBLIC_LINK_LIBS sar::core sar::camera sar::scene sar::sensing sar::rig)

sar_add_test(NAME sim/simulator_test SRCS src/simulator_test.cc LINK_LIBS sar::sim LABELS gl)
