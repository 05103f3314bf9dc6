sar_add_library(NAME touch
  SRCS src/touch.cc
  PUBLIC_LINK_LIBS sar::core sar::camera sar::sensing)

sar_add_test(NAME touch/touch_test SRCS src/touch_test.cc LINK_LIBS sar::touch sar::sim sar::devices LABELS gl)
