sar_add_library(NAME scene
  SRCS src/scene.cc src/scene_renderer.cc src/picture.cc src/view_geometry.cc
  PUBLIC_LINK_LIBS sar::core sar::camera sar::assets sar::gfx)

sar_add_test(NAME scene/scene_test SRCS src/scene_test.cc LINK_LIBS sar::scene LABELS gl)
