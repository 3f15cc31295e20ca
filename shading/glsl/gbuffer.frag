#version 330
// G-buffer: what the per-fragment program sees at each pixel, in float, for the float64 reference.
in vec3 v_position;
in vec3 v_normal;
uniform float u_material_index;
layout(location = 0) out vec4 g_position;  // view-space position, 1 where covered
layout(location = 1) out vec4 g_normal;    // interpolated normal (not normalized), facing: +1 front, -1 back
layout(location = 2) out vec4 g_material;  // material index
void main() {
    g_position = vec4(v_position, 1.0);
    g_normal = vec4(v_normal, gl_FrontFacing ? 1.0 : -1.0);
    g_material = vec4(u_material_index, 0.0, 0.0, 1.0);
}
