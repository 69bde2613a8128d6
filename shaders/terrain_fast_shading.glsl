// Fast terrain (software tier): the per-vertex colour with the road and its edge lines
// painted from the interpolated road cover, the ground grid, one bilinear shadow tap, and
// an approximate display gamma (a square root blend instead of pow). On llvmpipe a branch
// does not skip work (both sides run under a mask): only less work makes it faster.
// Included by terrain_fast.frag (with the shadow tap) and terrain_sunlit.frag (SUNLIT
// defined: without it, for the ground no vehicle's shadow can reach).
#include "lighting.glsl"

uniform vec3 u_road_linear;       // road and edge colours, linear
uniform vec3 u_road_edge_linear;
uniform vec3 u_grid_linear;
uniform float u_grid_strength;

in vec3 v_world;
in vec3 v_albedo;
in float v_road;
in vec3 v_ambient;
in float v_sun;
in vec3 v_shadow;
in float v_fog;

out vec4 f_color;

// ``w``: the world position's screen derivative (fwidth), shared by both grids: the
// derivative of coord / spacing is w / spacing.
float grid_line(vec2 coord, vec2 w, float spacing, float width_px) {
    vec2 c = coord / spacing;
    vec2 g = abs(fract(c - 0.5) - 0.5) / max(w / spacing, vec2(1e-6));
    return 1.0 - min(min(g.x, g.y) / width_px, 1.0);
}

void main() {
    float fw = max(fwidth(v_road), 1e-4);
    float edge = 1.0 - smoothstep(0.02 - fw, 0.02 + fw, abs(v_road - 0.6));
    vec3 albedo = mix(v_albedo, u_road_linear, smoothstep(0.45 - fw, 0.55 + fw, v_road));
    albedo = mix(albedo, u_road_edge_linear, edge * step(0.5, v_road));
    vec2 cell = fwidth(v_world.xy);
    float size = max(cell.x, cell.y);
    float minor = grid_line(v_world.xy, cell, 1.0, 1.0) * (1.0 - smoothstep(0.08, 0.25, size))
        * 0.45;
    float major = grid_line(v_world.xy, cell, 10.0, 1.4) * (1.0 - smoothstep(0.8, 2.5, size));
    float line = max(minor, major) * u_grid_strength * (1.0 - 0.85 * v_road);
    albedo = mix(albedo, u_grid_linear, line);
    float lit = 1.0;
#ifndef SUNLIT
    if (all(greaterThan(v_shadow, vec3(0.0))) && all(lessThan(v_shadow, vec3(1.0)))) {
        lit = texture(u_shadow_map, vec3(v_shadow.xy, v_shadow.z - 0.0015));
    }
#endif
    vec3 color = albedo * (v_ambient + SUN_COLOR * (v_sun * lit));
    color = mix(color, u_fog_color, v_fog);
    // to_display with pow(c, 1 / 2.2) as 1.138 sqrt(c) - 0.138 c (within 3 of 255 levels).
    color = clamp(color / (1.0 + 0.15 * color), 0.0, 1.0);
    f_color = vec4(1.138 * sqrt(color) - 0.138 * color, 1.0);
}
