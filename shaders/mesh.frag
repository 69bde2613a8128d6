#version 330
#include "lighting.glsl"

uniform vec3 u_highlight_color;

in vec3 v_world;
in vec3 v_normal;
in vec3 v_albedo;
in float v_highlight;

out vec4 f_color;

void main() {
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;
    vec3 albedo = pow(clamp(v_albedo, 0.0, 1.0), vec3(2.2));
    vec3 color = shade(albedo, n, v_world, 0.35);
    // Rim glow where a driving limit bites on this frame.
    vec3 view = normalize(u_camera_pos - v_world);
    float rim = pow(1.0 - max(dot(n, view), 0.0), 2.0);
    color += u_highlight_color * v_highlight * (0.25 + 1.2 * rim);
    f_color = vec4(to_display(apply_fog(color, v_world)), 1.0);
}
