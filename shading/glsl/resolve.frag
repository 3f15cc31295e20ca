#version 330
// SSAA resolve: each output pixel is the box-filtered mean of its FACTOR x FACTOR samples.
uniform sampler2D u_samples;
out vec4 f_color;
void main() {
    ivec2 base = ivec2(gl_FragCoord.xy) * FACTOR;
    vec4 sum = vec4(0.0);
    for (int j = 0; j < FACTOR; ++j)
        for (int i = 0; i < FACTOR; ++i)
            sum += texelFetch(u_samples, base + ivec2(i, j), 0);
    f_color = sum / float(FACTOR * FACTOR);
}
