#version 330
// Per-fragment (Phong) lighting: this stage only transforms; position and normal are interpolated.
#include "common.glsl"
in vec3 in_position;
in vec3 in_normal;
out vec3 v_position;
out vec3 v_normal;
void main() {
    vec4 p = u_modelview * vec4(in_position, 1.0);
    v_position = p.xyz;
    v_normal = u_normal_matrix * in_normal;
    gl_Position = u_projection * p;
}
