sar_add_library(NAME media
  SRCS src/video.cc src/playback.cc
  PUBLIC_LINK_LIBS sar::core sar::assets
  PRIVATE_LINK_LIBS opencv_core opencv_imgproc opencv_videoio Threads::Threads)

sar_add_test(NAME media/video_test SRCS src/video_test.cc
  LINK_LIBS sar::media opencv_core opencv_imgproc opencv_videoio)
