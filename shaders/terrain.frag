#version 330
// Lit terrain with a world-space ground grid (1 m minor lines, 10 m major lines) and the
// heightfield's road cover painted as asphalt with edge lines.
#include "lighting.glsl"

uniform vec3 u_ground_color;
uniform vec3 u_slope_color;
uniform vec3 u_grid_color;
uniform float u_grid_strength;
uniform sampler2D u_road;      // road cover per heightfield vertex: 0.5 on the road's edge,
                               // ramping from 1 to 0 over 3 m (1 x 1 zero: no road)
uniform vec2 u_road_origin;    // world xy of the first vertex
uniform vec2 u_road_extent;    // world size from the first vertex to the last
uniform vec3 u_road_color;
uniform vec3 u_road_edge_color;

in vec3 v_world;
in vec3 v_normal;

out vec4 f_color;

float grid_line(vec2 coord, float spacing, float width_px) {
    vec2 c = coord / spacing;
    vec2 w = fwidth(c);
    vec2 g = abs(fract(c - 0.5) - 0.5) / max(w, vec2(1e-6));
    return 1.0 - min(min(g.x, g.y) / width_px, 1.0);
}

float road_cover(vec2 world) {
    vec2 texels = vec2(textureSize(u_road, 0));
    vec2 t = (world - u_road_origin) / max(u_road_extent, vec2(1e-6));
    return texture(u_road, (t * (texels - 1.0) + 0.5) / texels).r;
}

void main() {
    vec3 n = normalize(v_normal);
    float slope = 1.0 - clamp(n.z, 0.0, 1.0);
    vec3 albedo = mix(u_ground_color, u_slope_color, smoothstep(0.05, 0.35, slope));
    // Road: asphalt where the cover is over a half, a 12 cm line 30 cm inside its edge.
    float road = road_cover(v_world.xy);
    float fw = max(fwidth(road), 1e-4);
    float edge = 1.0 - smoothstep(0.02 - fw, 0.02 + fw, abs(road - 0.6));
    albedo = mix(albedo, u_road_color, smoothstep(0.45 - fw, 0.55 + fw, road));
    albedo = mix(albedo, u_road_edge_color, edge * step(0.5, road));
    albedo = pow(albedo, vec3(2.2));
    // Fade the grid where its cells get smaller than a few pixels (no moire far away).
    vec2 cell = fwidth(v_world.xy);
    float minor_fade = 1.0 - smoothstep(0.08, 0.25, max(cell.x, cell.y));
    float major_fade = 1.0 - smoothstep(0.8, 2.5, max(cell.x, cell.y));
    float minor = grid_line(v_world.xy, 1.0, 1.0) * minor_fade * 0.45;
    float major = grid_line(v_world.xy, 10.0, 1.4) * major_fade;
    float line = max(minor, major) * u_grid_strength * (1.0 - 0.85 * road);
    vec3 grid = pow(u_grid_color, vec3(2.2));
    albedo = mix(albedo, grid, line);
    vec3 color = shade(albedo, n, v_world, 0.05);
    f_color = vec4(to_display(apply_fog(color, v_world)), 1.0);
}
