#version 330
// One segment of a polyline -> a screen-space quad. Where two segments meet (a joint),
// both put their shared edge across the polyline's tangent there, with the same two
// corners, so the pieces of a polyline tile without overlap or gap: a translucent path is
// blended exactly once along its length. Polyline ends get a small square cap.
layout(lines) in;
layout(triangle_strip, max_vertices = 4) out;

uniform vec2 u_viewport;      // pixels
uniform float u_width;        // pixels
// The projection's clip-depth constant (-2 far near / (far - near)): a point pulled a
// fraction r of its distance towards the eye has its clip z moved by u_depth_c r / (1 - r)
// at the same clip w, so it stays where it is on screen.
uniform float u_depth_c;

in vec4 g_color[];
in vec4 g_tangent[];
in float g_joint[];
in float g_pull[];
out vec4 f_line_color;
out float f_across;

// Screen-space unit tangent of a joint at clip position c, or (0, 0) if there is none.
vec2 joint_dir(vec4 c, vec4 dc, float joint, vec2 dir) {
    if (joint < 0.5) return vec2(0.0);
    // d(c.xy / c.w) = (dc.xy c.w - c.xy dc.w) / c.w^2, in pixels.
    vec2 t = (dc.xy * c.w - c.xy * dc.w) * u_viewport;
    float len = length(t);
    if (len < 1e-12 * c.w * c.w) return vec2(0.0);
    t /= len;
    float along = dot(t, dir);
    // Foreshortened so far that the edge would be nearly along the segment: cap instead.
    return abs(along) < 0.2 ? vec2(0.0) : t * sign(along);
}

void main() {
    vec4 a = gl_in[0].gl_Position;
    vec4 b = gl_in[1].gl_Position;
    float joint_a = g_joint[0], joint_b = g_joint[1];
    float pull_a = g_pull[0], pull_b = g_pull[1];
    // Clip against the near plane so segments behind the camera do not explode.
    float near_a = a.z + a.w, near_b = b.z + b.w;
    if (near_a < 0.0 && near_b < 0.0) return;
    if (near_a < 0.0) {
        float t = near_a / (near_a - near_b);
        a = mix(a, b, t); pull_a = mix(pull_a, pull_b, t); joint_a = 0.0;
    }
    if (near_b < 0.0) {
        float t = near_b / (near_b - near_a);
        b = mix(b, a, t); pull_b = mix(pull_b, pull_a, t); joint_b = 0.0;
    }
    vec2 half_vp = u_viewport * 0.5;
    vec2 sa = a.xy / a.w * half_vp;
    vec2 sb = b.xy / b.w * half_vp;
    vec2 dir = sb - sa;
    float len = length(dir);
    dir = len > 1e-6 ? dir / len : vec2(1.0, 0.0);
    float half_width = u_width * 0.5;
    vec2 normal = vec2(-dir.y, dir.x) * half_width;
    vec2 ext = dir * u_width * 0.25;
    // Offsets (pixels) of the left (+) corner at each end; the right corner is mirrored.
    vec2 ta = joint_dir(a, g_tangent[0], joint_a, dir);
    vec2 tb = joint_dir(b, g_tangent[1], joint_b, dir);
    vec2 left_a = ta == vec2(0.0) ? normal - ext : vec2(-ta.y, ta.x) * half_width;
    vec2 right_a = ta == vec2(0.0) ? -normal - ext : -vec2(-ta.y, ta.x) * half_width;
    vec2 left_b = tb == vec2(0.0) ? normal + ext : vec2(-tb.y, tb.x) * half_width;
    vec2 right_b = tb == vec2(0.0) ? -normal + ext : -vec2(-tb.y, tb.x) * half_width;
    float bias_a = -u_depth_c * pull_a / (1.0 - pull_a);
    float bias_b = -u_depth_c * pull_b / (1.0 - pull_b);
    f_line_color = g_color[0]; f_across = 1.0;
    gl_Position = vec4(a.xy + left_a / half_vp * a.w, a.z - bias_a, a.w); EmitVertex();
    f_line_color = g_color[0]; f_across = -1.0;
    gl_Position = vec4(a.xy + right_a / half_vp * a.w, a.z - bias_a, a.w); EmitVertex();
    f_line_color = g_color[1]; f_across = 1.0;
    gl_Position = vec4(b.xy + left_b / half_vp * b.w, b.z - bias_b, b.w); EmitVertex();
    f_line_color = g_color[1]; f_across = -1.0;
    gl_Position = vec4(b.xy + right_b / half_vp * b.w, b.z - bias_b, b.w); EmitVertex();
    EndPrimitive();
}
