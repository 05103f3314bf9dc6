# The GL loader table, generated at build time from the system's Khronos header.
set(gl_header /usr/include/GL/glcorearb.h)
set(gl_gen_dir ${CMAKE_CURRENT_BINARY_DIR}/generated)
add_custom_command(
  OUTPUT ${gl_gen_dir}/gl_api.h ${gl_gen_dir}/gl_api.cc
  COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/gen_gl_loader.py ${gl_header} ${gl_gen_dir}
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/gen_gl_loader.py ${gl_header}
  COMMENT "Generating the OpenGL 4.5 core loader")

sar_add_library(NAME gfx
  SRCS src/platform.cc src/platform_egl.cc src/platform_osmesa.cc src/platform_window.cc
       src/gl_objects.cc src/render_target.cc src/gpu_mesh.cc src/renderer.cc
       ${gl_gen_dir}/gl_api.cc
  PUBLIC_LINK_LIBS sar::core sar::assets
  PRIVATE_LINK_LIBS sar::shaders PkgConfig::EGL glfw ${CMAKE_DL_LIBS})
target_include_directories(sar_gfx PRIVATE ${gl_gen_dir})
# The generated file is long and mechanical; keep its warnings out of the way.
set_source_files_properties(${gl_gen_dir}/gl_api.cc PROPERTIES COMPILE_OPTIONS "-w")

sar_add_test(NAME gfx/platform_test SRCS src/platform_test.cc LINK_LIBS sar::gfx LABELS gl)
sar_add_test(NAME gfx/renderer_test SRCS src/renderer_test.cc LINK_LIBS sar::gfx LABELS gl)
