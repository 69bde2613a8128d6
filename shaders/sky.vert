#version 330
// Full-screen triangle; each corner carries its view ray, interpolated to every pixel
// (a perspective camera's ray direction is linear across the screen).
uniform mat4 u_inv_view_proj;

out vec3 v_ray;

void main() {
    vec2 pos = vec2(float((gl_VertexID & 1) << 2) - 1.0, float((gl_VertexID & 2) << 1) - 1.0);
    vec4 far_point = u_inv_view_proj * vec4(pos, 1.0, 1.0);
    vec4 near_point = u_inv_view_proj * vec4(pos, -1.0, 1.0);
    v_ray = far_point.xyz / far_point.w - near_point.xyz / near_point.w;
    gl_Position = vec4(pos, 0.9999, 1.0);
}
