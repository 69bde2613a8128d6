// Shared lighting: sun + sky hemisphere, PCF shadows from the sun's shadow map, fog.
uniform vec3 u_light_dir;        // unit vector towards the sun (world)
uniform vec3 u_camera_pos;
uniform mat4 u_light_vp;         // world -> sun clip space
uniform sampler2DShadow u_shadow_map;
uniform vec2 u_shadow_texel;     // 1 / shadow map size
uniform vec3 u_fog_color;
uniform float u_fog_density;

const vec3 SUN_COLOR = vec3(1.00, 0.95, 0.86) * 1.05;
const vec3 SKY_COLOR = vec3(0.55, 0.66, 0.82) * 0.75;
const vec3 GROUND_BOUNCE = vec3(0.42, 0.38, 0.32) * 0.35;

float sun_visibility(vec3 world_pos, vec3 n) {
    float cos_l = max(dot(n, u_light_dir), 0.0);
    vec3 biased = world_pos + n * 0.04 * (1.0 - cos_l) + u_light_dir * 0.02;
    vec4 clip = u_light_vp * vec4(biased, 1.0);
    vec3 uvz = clip.xyz / clip.w * 0.5 + 0.5;
    if (uvz.x <= 0.0 || uvz.x >= 1.0 || uvz.y <= 0.0 || uvz.y >= 1.0 || uvz.z >= 1.0) {
        return 1.0;
    }
    // Four bilinear comparison taps (hardware 2x2 PCF each): soft edges, cheap on llvmpipe.
    float ref = uvz.z - 0.0015;
    vec2 d = u_shadow_texel * 0.75;
    float sum = texture(u_shadow_map, vec3(uvz.xy + vec2(-d.x, -d.y), ref))
              + texture(u_shadow_map, vec3(uvz.xy + vec2(d.x, -d.y), ref))
              + texture(u_shadow_map, vec3(uvz.xy + vec2(-d.x, d.y), ref))
              + texture(u_shadow_map, vec3(uvz.xy + vec2(d.x, d.y), ref));
    return sum * 0.25;
}

vec3 shade(vec3 albedo, vec3 n, vec3 world_pos, float specular) {
    float sun = max(dot(n, u_light_dir), 0.0) * sun_visibility(world_pos, n);
    float hemi = n.z * 0.5 + 0.5;
    vec3 ambient = mix(GROUND_BOUNCE, SKY_COLOR, hemi);
    vec3 view = normalize(u_camera_pos - world_pos);
    vec3 half_vec = normalize(view + u_light_dir);
    float spec = pow(max(dot(n, half_vec), 0.0), 48.0) * specular * step(0.001, sun);
    vec3 color = albedo * (ambient + SUN_COLOR * sun) + SUN_COLOR * spec;
    return color;
}

vec3 apply_fog(vec3 color, vec3 world_pos) {
    float dist = length(u_camera_pos - world_pos);
    float fog = 1.0 - exp(-pow(dist * u_fog_density, 2.0));
    return mix(color, u_fog_color, clamp(fog, 0.0, 1.0));
}

vec3 to_display(vec3 linear_color) {
    // Gentle filmic shoulder, then gamma 2.2.
    vec3 c = linear_color / (1.0 + 0.15 * linear_color);
    return pow(clamp(c, 0.0, 1.0), vec3(1.0 / 2.2));
}
