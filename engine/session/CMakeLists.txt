sar_add_library(NAME session
  SRCS src/session_log.cc src/session.cc src/scripted_operator.cc src/runtime.cc src/outline_check.cc src/report.cc src/rig_check.cc
       src/verifier.cc
  PUBLIC_LINK_LIBS sar::lesson sar::touch sar::media sar::rig sar::sensing
  PRIVATE_LINK_LIBS sar::devices sar::tracking sar::scene sar::gfx nlohmann_json::nlohmann_json opencv_core
                    opencv_imgproc opencv_ximgproc opencv_videoio Threads::Threads)

sar_add_test(NAME session/session_test SRCS src/session_test.cc
  LINK_LIBS sar::session sar::devices sar::sim nlohmann_json::nlohmann_json LABELS gl)

sar_add_test(NAME session/outline_check_test SRCS src/outline_check_test.cc
  LINK_LIBS sar::session sar::devices sar::sim sar::scene opencv_core opencv_imgproc LABELS gl)

sar_add_test(NAME session/rig_check_test SRCS src/rig_check_test.cc
  LINK_LIBS sar::session sar::devices sar::sim sar::scene opencv_core opencv_imgproc LABELS gl)
