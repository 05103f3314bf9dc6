# Shaders are embedded into the binary at build time: no runtime search for shader files.
set(SAR_SHADER_SOURCES mesh.vert mesh.frag fullscreen.vert remap.frag)
list(TRANSFORM SAR_SHADER_SOURCES PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/ OUTPUT_VARIABLE shader_paths)
set(generated ${CMAKE_CURRENT_BINARY_DIR}/embedded_shaders.cc)
string(REPLACE ";" "|" shader_list "${shader_paths}")  # no ; on a command line
add_custom_command(
  OUTPUT ${generated}
  COMMAND ${CMAKE_COMMAND} -DOUT=${generated} "-DFILES=${shader_list}" -P ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  DEPENDS ${shader_paths} ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  COMMENT "Embedding shaders"
  VERBATIM)
add_library(sar_shaders STATIC ${generated})
add_library(sar::shaders ALIAS sar_shaders)
target_include_directories(sar_shaders PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
