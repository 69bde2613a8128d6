#version 330
// Fast terrain (software tier): colour, light, road cover, shadow-map coordinates and fog
// per vertex; the fragment shader only paints the road's edges, the grid and one shadow tap.
#include "lighting.glsl"

uniform mat4 u_view_proj;
uniform vec3 u_ground_color;
uniform vec3 u_slope_color;
uniform sampler2D u_road;      // road cover per heightfield vertex (1 x 1 zero: no road)
uniform vec2 u_road_origin;
uniform vec2 u_road_extent;

in vec3 in_position;
in vec3 in_normal;

out vec3 v_world;
out vec3 v_albedo;   // linear ground / slope colour
out float v_road;
out vec3 v_ambient;
out float v_sun;
out vec3 v_shadow;
out float v_fog;
// The same depth in terrain_sunlit, which draws these triangles again where this one did.
invariant gl_Position;

void main() {
    vec3 n = normalize(in_normal);
    v_world = in_position;
    float slope = 1.0 - clamp(n.z, 0.0, 1.0);
    v_albedo = pow(mix(u_ground_color, u_slope_color, smoothstep(0.05, 0.35, slope)), vec3(2.2));
    vec2 texels = vec2(textureSize(u_road, 0));
    vec2 t = (in_position.xy - u_road_origin) / max(u_road_extent, vec2(1e-6));
    v_road = textureLod(u_road, (t * (texels - 1.0) + 0.5) / texels, 0.0).r;
    float cos_l = max(dot(n, u_light_dir), 0.0);
    v_sun = cos_l;
    v_ambient = mix(GROUND_BOUNCE, SKY_COLOR, n.z * 0.5 + 0.5);
    vec3 biased = in_position + n * 0.04 * (1.0 - cos_l) + u_light_dir * 0.02;
    vec4 clip = u_light_vp * vec4(biased, 1.0);  // orthographic: w = 1, linear over a face
    v_shadow = clip.xyz * 0.5 + 0.5;
    float dist = length(u_camera_pos - in_position);
    v_fog = clamp(1.0 - exp(-pow(dist * u_fog_density, 2.0)), 0.0, 1.0);
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}
