#version 330
in vec3 v_color;
#ifdef TWO_SIDED
in vec3 v_color_back;
#endif
uniform float u_opacity;
out vec4 f_color;
void main() {
#ifdef TWO_SIDED
    vec3 c = gl_FrontFacing ? v_color : v_color_back;
#else
    vec3 c = v_color;
#endif
    f_color = vec4(c, u_opacity);
}
