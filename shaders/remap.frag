#version 450 core
// Lens distortion as a post-process: each output pixel samples the distortion-free canvas where
// its (undistorted) ray lands. The map is computed on the CPU by camera::BuildDistortionRemap.
uniform sampler2D u_canvas;    // distortion-free render, GL orientation (row 0 at the bottom)
uniform sampler2D u_map;       // RG32F, output size, row 0 = top image row; canvas pixel (OpenCV)
uniform vec2 u_canvas_size;    // pixels
uniform int u_output_height;   // pixels

out vec4 frag_color;

void main() {
  ivec2 out_px = ivec2(gl_FragCoord.xy);
  out_px.y = u_output_height - 1 - out_px.y;  // OpenCV row
  vec2 src = texelFetch(u_map, out_px, 0).xy;
  if (src.x < -1.0e8) {
    frag_color = vec4(0.0, 0.0, 0.0, 1.0);
    return;
  }
  // OpenCV pixel centre (u, v) -> texture coordinate of a bottom-up texture.
  vec2 t = vec2((src.x + 0.5) / u_canvas_size.x, 1.0 - (src.y + 0.5) / u_canvas_size.y);
  frag_color = texture(u_canvas, t);
}
