pkg_check_modules(OPENNI2 REQUIRED IMPORTED_TARGET libopenni2)
sar_add_library(NAME sensing
  SRCS src/frames.cc src/recording.cc src/openni2_source.cc src/video_capture_source.cc src/v4l2_discovery.cc
  PUBLIC_LINK_LIBS sar::core sar::camera sar::assets
  PRIVATE_LINK_LIBS opencv_core opencv_imgcodecs opencv_imgproc opencv_videoio PkgConfig::OPENNI2)
# OpenNI2's headers are not warning-clean.
set_source_files_properties(src/openni2_source.cc PROPERTIES COMPILE_OPTIONS "-Wno-pedantic;-Wno-shadow;-Wno-unused-parameter")

sar_add_test(NAME sensing/sensing_test SRCS src/sensing_test.cc LINK_LIBS sar::sensing)
if(SAR_SANITIZE)
  # OpenNI2's drivers are unloaded before the leak check; the slow unwinder reaches libOpenNI2.
  set_property(TEST sensing/sensing_test APPEND PROPERTY ENVIRONMENT "ASAN_OPTIONS=fast_unwind_on_malloc=0")
endif()
