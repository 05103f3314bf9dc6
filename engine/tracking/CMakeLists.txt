# Stock PCL from Debian (libpcl-dev); its headers only in this module's sources.
find_package(PCL 1.12 REQUIRED COMPONENTS common kdtree search features registration sample_consensus)
sar_add_library(NAME tracking
  SRCS src/model.cc src/align.cc src/tracker.cc
  PUBLIC_LINK_LIBS sar::core sar::camera sar::assets sar::sensing
  PRIVATE_LINK_LIBS ${PCL_LIBRARIES})
target_include_directories(sar_tracking SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(sar_tracking PRIVATE ${PCL_DEFINITIONS})

sar_add_test(NAME tracking/tracking_test SRCS src/tracking_test.cc LINK_LIBS sar::tracking sar::sim LABELS gl)
# GCC 12 reports false positives inside Eigen's fixed-size vectors as PCL instantiates them
# (maybe-uninitialized, array-bounds on SSE loads); they are not in our code.
target_compile_options(sar_tracking PRIVATE -Wno-maybe-uninitialized -Wno-array-bounds)
