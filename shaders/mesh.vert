#version 450 core
// Meshes and lines in the workbench, seen from a camera or projector.
layout(location = 0) in vec3 a_position;  // object frame
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec4 a_color;
layout(location = 3) in vec2 a_uv;

uniform mat4 u_clip_from_object;   // projection * view * model, composed in double on the CPU
uniform mat4 u_eye_from_object;    // view * model (GL eye space), for lighting
uniform mat3 u_normal_eye_from_object;
uniform mat4 u_workbench_from_object;
uniform mat3 u_normal_workbench_from_object;

out vec3 v_position_eye;
out vec3 v_normal_eye;
out vec4 v_color;
out vec2 v_uv;
out vec3 v_position_workbench;
out vec3 v_normal_workbench;

void main() {
  v_position_eye = (u_eye_from_object * vec4(a_position, 1.0)).xyz;
  v_normal_eye = u_normal_eye_from_object * a_normal;
  v_color = a_color;
  v_uv = a_uv;
  v_position_workbench = (u_workbench_from_object * vec4(a_position, 1.0)).xyz;
  v_normal_workbench = u_normal_workbench_from_object * a_normal;
  gl_Position = u_clip_from_object * vec4(a_position, 1.0);
}
