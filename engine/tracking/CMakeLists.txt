# Parts' 6-DoF poses from the depth sensor, on the registration module; the placement check.
sar_add_library(NAME tracking
  SRCS src/tracker.cc src/placement.cc src/recognition.cc
  PUBLIC_LINK_LIBS sar::core sar::camera sar::sensing sar::registration)

sar_add_test(NAME tracking/tracking_test SRCS src/tracking_test.cc LINK_LIBS sar::tracking sar::sim sar::devices LABELS gl)
sar_add_test(NAME tracking/placement_test SRCS src/placement_test.cc LINK_LIBS sar::tracking sar::sim sar::devices LABELS gl)
sar_add_test(NAME tracking/recognition_test SRCS src/recognition_test.cc LINK_LIBS sar::tracking sar::sim sar::devices LABELS gl)
