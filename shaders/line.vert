#version 330
// Paths and gizmos: world-space polylines widened in screen space by line.geom.
uniform mat4 u_view_proj;

in vec3 in_position;
in vec4 in_color;
in vec3 in_tangent;  // unit tangent where two segments of a polyline meet, zero at an end

out vec4 g_color;
out vec4 g_tangent;  // clip-space direction of the tangent
out float g_joint;

void main() {
    g_color = in_color;
    g_tangent = u_view_proj * vec4(in_tangent, 0.0);
    g_joint = dot(in_tangent, in_tangent) > 0.25 ? 1.0 : 0.0;
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}
