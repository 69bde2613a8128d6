#version 330
// Paths and gizmos: world-space line segments widened in screen space by line.geom.
uniform mat4 u_view_proj;

in vec3 in_position;
in vec4 in_color;

out vec4 g_color;

void main() {
    g_color = in_color;
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}
