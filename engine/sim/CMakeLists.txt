sar_add_library(NAME sim
  SRCS src/rig.cc src/simulator.cc src/scan_path.cc
  PUBLIC_LINK_LIBS sar::core sar::camera sar::scene sar::sensing)
target_compile_definitions(sar_sim PRIVATE SAR_CONTENT_DIR="${PROJECT_SOURCE_DIR}/content")

sar_add_test(NAME sim/rig_test SRCS src/rig_test.cc LINK_LIBS sar::sim)
sar_add_test(NAME sim/simulator_test SRCS src/simulator_test.cc LINK_LIBS sar::sim LABELS gl)
