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
#ifdef SLOW_FRAGMENT
    // Test-only: SLOW_FRAGMENT more evaluations of the lighting, each on its own nudged normal so that the
    // compiler cannot hoist them out of the loop; the picture stays the same to far below one 8-bit step.
    vec3 acc = vec3(0.0);
    for (int i = 0; i < SLOW_FRAGMENT; ++i) acc += shade(v_position, normalize(n + vec3(float(i) * 1e-4)));
    n = normalize(n + acc * 1e-12);
#endif
    f_color = vec4(shade(v_position, n), u_opacity);
}
