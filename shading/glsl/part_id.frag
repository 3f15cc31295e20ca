#version 330
// Which part covers the pixel: u_part (part index + 1; 0 is the background) in the red, green and blue bytes.
uniform int u_part;
out vec4 f_color;
void main() {
    f_color = vec4(float(u_part & 255), float((u_part >> 8) & 255), float((u_part >> 16) & 255), 255.0) / 255.0;
}
