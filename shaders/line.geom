#version 330
layout(lines) in;
layout(triangle_strip, max_vertices = 4) out;

uniform vec2 u_viewport;      // pixels
uniform float u_width;        // pixels
uniform float u_depth_bias;   // pulls lines towards the camera in NDC depth

in vec4 g_color[];
out vec4 f_line_color;
out float f_across;

void main() {
    vec4 a = gl_in[0].gl_Position;
    vec4 b = gl_in[1].gl_Position;
    // Clip against the near plane so segments behind the camera do not explode.
    float near_a = a.z + a.w, near_b = b.z + b.w;
    if (near_a < 0.0 && near_b < 0.0) return;
    if (near_a < 0.0) a = mix(a, b, near_a / (near_a - near_b));
    if (near_b < 0.0) b = mix(b, a, near_b / (near_b - near_a));
    vec2 sa = a.xy / a.w * u_viewport * 0.5;
    vec2 sb = b.xy / b.w * u_viewport * 0.5;
    vec2 dir = sb - sa;
    float len = length(dir);
    dir = len > 1e-6 ? dir / len : vec2(1.0, 0.0);
    vec2 normal = vec2(-dir.y, dir.x) * u_width * 0.5;
    vec2 ext = dir * u_width * 0.25;
    vec2 off_a = (normal - ext) / (u_viewport * 0.5);
    vec2 off_b = (normal + ext) / (u_viewport * 0.5);
    float bias_a = u_depth_bias * a.w, bias_b = u_depth_bias * b.w;
    f_line_color = g_color[0]; f_across = 1.0;
    gl_Position = vec4(a.xy + off_a * a.w, a.z - bias_a, a.w); EmitVertex();
    f_line_color = g_color[0]; f_across = -1.0;
    gl_Position = vec4(a.xy - (normal + ext) / (u_viewport * 0.5) * a.w, a.z - bias_a, a.w);
    EmitVertex();
    f_line_color = g_color[1]; f_across = 1.0;
    gl_Position = vec4(b.xy + off_b * b.w, b.z - bias_b, b.w); EmitVertex();
    f_line_color = g_color[1]; f_across = -1.0;
    gl_Position = vec4(b.xy - (normal - ext) / (u_viewport * 0.5) * b.w, b.z - bias_b, b.w);
    EmitVertex();
    EndPrimitive();
}
