#version 330
// Paths and gizmos: world-space polylines widened in screen space by line.geom.
uniform mat4 u_view_proj;
uniform vec3 u_eye;
// How far a line is pulled towards the eye, so that the ground it lies on (drawn at a
// coarser level of detail, or bulging between the line's samples) does not hide it: the
// height it may be off, (x + y * distance) metres, along the view ray (over the sine of
// the ray's angle with the ground, at least z), as a fraction of the distance.
uniform vec3 u_pull;

in vec3 in_position;
in vec4 in_color;
in vec3 in_tangent;  // unit tangent where two segments of a polyline meet, zero at an end

out vec4 g_color;
out vec4 g_tangent;  // clip-space direction of the tangent
out float g_joint;
out float g_pull;  // fraction of the distance to the eye

void main() {
    g_color = in_color;
    g_tangent = u_view_proj * vec4(in_tangent, 0.0);
    g_joint = dot(in_tangent, in_tangent) > 0.25 ? 1.0 : 0.0;
    vec3 ray = u_eye - in_position;
    float distance = max(length(ray), 1e-6);
    float rise = max(abs(ray.z) / distance, u_pull.z);
    g_pull = min((u_pull.x + u_pull.y * distance) / (rise * distance), 0.5);
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}
