sar_add_library(NAME assets
  SRCS src/image.cc src/mesh.cc src/mesh_gltf.cc src/mesh_assimp.cc src/mesh_ply.cc src/primitives.cc src/rests.cc src/cad.cc
  PUBLIC_LINK_LIBS sar::core
  PRIVATE_LINK_LIBS TinyGLTF::TinyGLTF assimp::assimp PkgConfig::STB sar_occt)

sar_add_test(NAME assets/image_test SRCS src/image_test.cc LINK_LIBS sar::assets)
sar_add_test(NAME assets/mesh_test SRCS src/mesh_test.cc LINK_LIBS sar::assets)
sar_add_test(NAME assets/cad_test SRCS src/cad_test.cc LINK_LIBS sar::assets sar_occt TKPrim)
