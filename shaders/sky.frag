#version 330
uniform mat4 u_inv_view_proj;
uniform vec3 u_horizon_color;
uniform vec3 u_zenith_color;
uniform vec3 u_light_dir;

in vec2 v_ndc;
out vec4 f_color;

void main() {
    vec4 far_point = u_inv_view_proj * vec4(v_ndc, 1.0, 1.0);
    vec4 near_point = u_inv_view_proj * vec4(v_ndc, -1.0, 1.0);
    vec3 ray = normalize(far_point.xyz / far_point.w - near_point.xyz / near_point.w);
    float up = clamp(ray.z, 0.0, 1.0);
    vec3 color = mix(u_horizon_color, u_zenith_color, pow(up, 0.6));
    float sun = pow(max(dot(ray, u_light_dir), 0.0), 300.0);
    color += vec3(1.0, 0.9, 0.7) * sun * 0.6;
    f_color = vec4(color, 1.0);
}
