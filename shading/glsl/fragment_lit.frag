#version 330
// Per-fragment (Phong) lighting: shade() runs here on the renormalized interpolated normal.
#include "lighting.glsl"
in vec3 v_position;
in vec3 v_normal;
uniform float u_opacity;
out vec4 f_color;
void main() {
    // An interpolated normal can be zero (opposite vertex normals); then face the eye.
    vec3 n = safe_normalize(v_normal, safe_normalize(-v_position, vec3(0.0, 0.0, 1.0)));
#ifdef TWO_SIDED
    if (!gl_FrontFacing) n = -n;
#endif
    f_color = vec4(shade(v_position, n), u_opacity);
}
