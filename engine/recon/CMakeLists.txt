# Part models from scans and their outlines (issue #8). Stock PCL from Debian, in the sources only.
find_package(PCL 1.12 REQUIRED COMPONENTS common kdtree search features sample_consensus segmentation surface registration)
sar_add_library(NAME recon
  SRCS src/outline.cc
  PUBLIC_LINK_LIBS sar::core sar::assets
  PRIVATE_LINK_LIBS ${PCL_LIBRARIES})
target_include_directories(sar_recon SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(sar_recon PRIVATE ${PCL_DEFINITIONS})
target_compile_options(sar_recon PRIVATE -Wno-maybe-uninitialized -Wno-array-bounds)  # see engine/tracking

sar_add_test(NAME recon/outline_test SRCS src/outline_test.cc LINK_LIBS sar::recon)
target_sources(sar_recon PRIVATE src/fusion.cc src/scanner.cc src/scan_frame.cc src/scan_segment.cc src/scan_register.cc src/pose_graph.cc
                                 src/mesh_repair.cc src/scan_color.cc src/scan_eval.cc src/free_space.cc src/next_rest.cc)
target_link_libraries(sar_recon PUBLIC sar::camera sar::sensing PRIVATE sar::registration opencv_core)
sar_add_test(NAME recon/scan_frame_test SRCS src/scan_frame_test.cc LINK_LIBS sar::recon)
sar_add_test(NAME recon/scan_test SRCS src/scan_test.cc LINK_LIBS sar::recon sar::sim LABELS gl)
sar_add_test(NAME recon/scanner_test SRCS src/scanner_test.cc LINK_LIBS sar::recon sar::sim sar::tracking sar::devices LABELS gl)
# PCL's ICP in the test: an alignment to check the scan report against that shares no code with the scanner.
target_include_directories(recon_scanner_test SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(recon_scanner_test PRIVATE ${PCL_DEFINITIONS})
target_link_libraries(recon_scanner_test PRIVATE ${PCL_LIBRARIES})
target_compile_options(recon_scanner_test PRIVATE -Wno-maybe-uninitialized -Wno-array-bounds)
