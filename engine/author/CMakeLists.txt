# Lessons drafted from CAD assemblies (docs/cad.md, "From CAD to lesson").
sar_add_library(NAME author
  SRCS src/draft.cc
  PUBLIC_LINK_LIBS sar::core sar::assets
  PRIVATE_LINK_LIBS sar::recon sar::scene)

sar_add_test(NAME author/draft_test SRCS src/draft_test.cc LINK_LIBS sar::author sar::lesson sar::scene sar_occt TKPrim LABELS gl)
