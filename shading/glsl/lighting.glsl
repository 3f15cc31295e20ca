// The lab's additive lighting model, shared verbatim by the per-vertex and per-fragment programs.
//   I = Ca*Ia + Cd*Id + Cs*Is,  Ia = La*Ka,  Id = Li*Kd*max(n.l, 0),  Is = Li*Ks*max(n.h, 0)^Ns,
//   h = normalize(l + v), specular only where n.l > 0, optional attenuation Li/d^2.
// Everything is in view space: the eye is at the origin. Which terms exist is decided by defines:
//   HAS_AMBIENT, HAS_DIFFUSE, HAS_SPECULAR, HAS_ATTENUATION, NUM_LIGHTS (>= 1).
// shading/reference.py evaluates the same equation, with the same guards, in float64.

#ifndef NUM_LIGHTS
#define NUM_LIGHTS 1
#endif

// Below this squared length a direction is undefined and a fallback is used.
const float LIGHTING_EPS = 1e-12;
// Attenuation divides by max(d^2, MIN_D2): a light at the surface gives a large, finite value.
const float MIN_D2 = 1e-6;

uniform vec3 u_light_position[NUM_LIGHTS];  // view space
uniform vec3 u_light_color[NUM_LIGHTS];     // Li: colour times intensity
#ifdef HAS_AMBIENT
uniform vec3 u_ambient;                     // La
uniform vec3 u_ka;
#endif
#ifdef HAS_DIFFUSE
uniform vec3 u_kd;
#endif
#ifdef HAS_SPECULAR
uniform vec3 u_ks;
uniform float u_ns;
#endif
uniform vec3 u_coefficients;                // Ca, Cd, Cs

// A unit vector along v, or `fallback` where v has no direction.
vec3 safe_normalize(vec3 v, vec3 fallback) {
    float len2 = dot(v, v);
    return len2 > LIGHTING_EPS ? v * inversesqrt(len2) : fallback;
}

// max(x, 0)^ns with pow(0, 0) defined as 1 (GLSL leaves it undefined) and no pow of a negative base.
float specular_power(float x, float ns) {
    if (ns <= 0.0) return 1.0;
    return x > 0.0 ? pow(x, ns) : 0.0;
}

// p: view-space position; n: unit normal facing the side being lit.
vec3 shade(vec3 p, vec3 n) {
    vec3 color = vec3(0.0);
#ifdef HAS_AMBIENT
    color += u_coefficients.x * u_ambient * u_ka;
#endif
#if defined(HAS_DIFFUSE) || defined(HAS_SPECULAR)
    vec3 v = safe_normalize(-p, n);
    for (int i = 0; i < NUM_LIGHTS; ++i) {
        vec3 to_light = u_light_position[i] - p;
        float d2 = dot(to_light, to_light);
        vec3 l = safe_normalize(to_light, n);
        vec3 li = u_light_color[i];
#ifdef HAS_ATTENUATION
        li /= max(d2, MIN_D2);
#endif
        float ndotl = dot(n, l);
        if (ndotl > 0.0) {
#ifdef HAS_DIFFUSE
            color += u_coefficients.y * li * u_kd * ndotl;
#endif
#ifdef HAS_SPECULAR
            vec3 h = safe_normalize(l + v, n);
            color += u_coefficients.z * li * u_ks * specular_power(dot(n, h), u_ns);
#endif
        }
    }
#endif
    return color;
}
