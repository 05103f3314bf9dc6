#version 450 core
// Unlit (projected light is unlit by default) or simple lit: Lambert with a light at the eye.
in vec3 v_position_eye;
in vec3 v_normal_eye;
in vec4 v_color;
in vec2 v_uv;
in vec3 v_position_workbench;
in vec3 v_normal_workbench;

uniform vec4 u_color;            // material colour x style colour
uniform bool u_lit;
uniform float u_ambient;         // lit only: share of light that does not depend on the angle
uniform bool u_use_vertex_color;
uniform bool u_use_texture;
uniform sampler2D u_texture;
uniform int u_output;            // 0 colour, 1 workbench position, 2 workbench normal as 0.5 + 0.5 n

out vec4 frag_color;

void main() {
  if (u_output == 1) {
    frag_color = vec4(v_position_workbench, 1.0);
    return;
  }
  if (u_output == 2) {
    vec3 n = normalize(v_normal_workbench);
    // The side the viewer sees: flip normals of back faces towards the viewer.
    frag_color = vec4(0.5 + 0.5 * (gl_FrontFacing ? n : -n), 1.0);
    return;
  }
  vec4 c = u_color;
  if (u_use_vertex_color) c *= v_color;
  if (u_use_texture) c *= texture(u_texture, v_uv);
  if (u_lit) {
    vec3 n = normalize(v_normal_eye);
    if (!gl_FrontFacing) n = -n;
    float diffuse = max(dot(n, normalize(-v_position_eye)), 0.0);
    c.rgb *= u_ambient + (1.0 - u_ambient) * diffuse;
  }
  frag_color = c;
}
