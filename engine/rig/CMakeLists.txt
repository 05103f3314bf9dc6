sar_add_library(NAME rig
  SRCS src/rig.cc src/projector_view.cc src/starter.cc
  PUBLIC_LINK_LIBS sar::core sar::camera sar::scene)
target_compile_definitions(sar_rig PRIVATE SAR_CONTENT_DIR="${PROJECT_SOURCE_DIR}/content")

sar_add_test(NAME rig/rig_test SRCS src/rig_test.cc LINK_LIBS sar::rig)
