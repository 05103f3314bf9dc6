sar_add_library(NAME lesson
  SRCS src/lesson.cc src/compose.cc src/check.cc src/bench_geometry.cc src/top_view.cc src/canvas.cc src/bench_check.cc
  PUBLIC_LINK_LIBS sar::core sar::scene
  PRIVATE_LINK_LIBS sar::text sar::media sar::assets nlohmann_json::nlohmann_json)

sar_add_test(NAME lesson/lesson_test SRCS src/lesson_test.cc LINK_LIBS sar::lesson sar::sim LABELS gl)
