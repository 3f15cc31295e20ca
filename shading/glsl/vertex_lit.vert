#version 330
// Per-vertex (Gouraud) lighting: shade() runs here; the rasterizer interpolates the colour.
#include "common.glsl"
#include "lighting.glsl"
in vec3 in_position;
in vec3 in_normal;
out vec3 v_color;
#ifdef TWO_SIDED
out vec3 v_color_back;
#endif
void main() {
    vec4 p = u_modelview * vec4(in_position, 1.0);
    vec3 n = safe_normalize(u_normal_matrix * in_normal, vec3(0.0, 0.0, 1.0));
    v_color = shade(p.xyz, n);
#ifdef TWO_SIDED
    v_color_back = shade(p.xyz, -n);
#endif
    gl_Position = u_projection * p;
}
