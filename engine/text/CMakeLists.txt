pkg_check_modules(FREETYPE REQUIRED IMPORTED_TARGET freetype2)
sar_add_library(NAME text
  SRCS src/utf8.cc src/font.cc src/text_layout.cc
  PUBLIC_LINK_LIBS sar::core sar::assets
  PRIVATE_LINK_LIBS PkgConfig::FREETYPE)
target_compile_definitions(sar_text PRIVATE SAR_DEFAULT_FONT_DIR="/usr/share/fonts/truetype/dejavu")

sar_add_test(NAME text/text_test SRCS src/text_test.cc LINK_LIBS sar::text)
