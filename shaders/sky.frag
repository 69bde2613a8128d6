#version 330
uniform vec3 u_horizon_color;
uniform vec3 u_zenith_color;
uniform vec3 u_light_dir;

in vec3 v_ray;
out vec4 f_color;

void main() {
    vec3 ray = normalize(v_ray);
    float up = clamp(ray.z, 0.0, 1.0);
    vec3 color = mix(u_horizon_color, u_zenith_color, pow(up, 0.6));
    float sun = pow(max(dot(ray, u_light_dir), 0.0), 300.0);
    color += vec3(1.0, 0.9, 0.7) * sun * 0.6;
    f_color = vec4(color, 1.0);
}
