#version 330
// Instanced vehicle parts: one mesh, one 4x4 world transform and one paint colour per instance.
uniform mat4 u_view_proj;

in vec3 in_position;
in vec3 in_normal;
in vec3 in_color;
in float in_paint;      // 1 on the body paint: the vehicle's colour replaces it
in mat4 in_model;
in vec4 in_tint;        // rgb = the vehicle's paint colour, a = limit highlight (0..1)

out vec3 v_world;
out vec3 v_normal;
out vec3 v_albedo;
out float v_highlight;

void main() {
    vec4 world = in_model * vec4(in_position, 1.0);
    v_world = world.xyz;
    v_normal = mat3(in_model) * in_normal;
    v_albedo = mix(in_color, in_tint.rgb, in_paint);
    v_highlight = in_tint.a;
    gl_Position = u_view_proj * world;
}
