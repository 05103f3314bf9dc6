# Registering a model to a cloud: models from meshes and points, sensor preprocessing, FPFH,
# RANSAC and ICP. Shared by tracking and recon. Stock PCL from Debian (libpcl-dev); its headers
# only in this module's sources.
find_package(PCL 1.12 REQUIRED COMPONENTS common kdtree search features registration sample_consensus segmentation)
sar_add_library(NAME registration
  SRCS src/model.cc src/align.cc src/segment.cc
  PUBLIC_LINK_LIBS sar::core sar::camera sar::assets sar::sensing
  PRIVATE_LINK_LIBS ${PCL_LIBRARIES})
target_include_directories(sar_registration SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(sar_registration PRIVATE ${PCL_DEFINITIONS})
# GCC 12 reports false positives inside Eigen's fixed-size vectors as PCL instantiates them
# (maybe-uninitialized, array-bounds on SSE loads); they are not in our code.
target_compile_options(sar_registration PRIVATE -Wno-maybe-uninitialized -Wno-array-bounds)

sar_add_test(NAME registration/registration_test SRCS src/registration_test.cc LINK_LIBS sar::registration)
