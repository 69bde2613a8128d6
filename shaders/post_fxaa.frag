#version 330
// The 3D view's colour scaled to the window through FXAA (Lottes' console variant: five
// luma taps find an edge, two or four taps along it blend it), in the view's texels.
uniform sampler2D u_image;
uniform vec2 u_texel;   // 1 / the view's size in texels

in vec2 v_uv;
out vec4 f_color;

const vec3 LUMA = vec3(0.299, 0.587, 0.114);
const float REDUCE_MIN = 1.0 / 128.0;
const float REDUCE_MUL = 1.0 / 8.0;
const float SPAN_MAX = 8.0;
const float EDGE_MIN = 0.04;   // skip pixels whose neighbourhood is this flat

void main() {
    vec3 m = texture(u_image, v_uv).rgb;
    float nw = dot(texture(u_image, v_uv + vec2(-0.5, -0.5) * u_texel).rgb, LUMA);
    float ne = dot(texture(u_image, v_uv + vec2(0.5, -0.5) * u_texel).rgb, LUMA);
    float sw = dot(texture(u_image, v_uv + vec2(-0.5, 0.5) * u_texel).rgb, LUMA);
    float se = dot(texture(u_image, v_uv + vec2(0.5, 0.5) * u_texel).rgb, LUMA);
    float lm = dot(m, LUMA);
    float lo = min(lm, min(min(nw, ne), min(sw, se)));
    float hi = max(lm, max(max(nw, ne), max(sw, se)));
    if (hi - lo < max(EDGE_MIN, hi * 0.125)) {
        f_color = vec4(m, 1.0);
        return;
    }
    vec2 dir = vec2(-((nw + ne) - (sw + se)), (nw + sw) - (ne + se));
    float reduce = max((nw + ne + sw + se) * 0.25 * REDUCE_MUL, REDUCE_MIN);
    float scale = 1.0 / (min(abs(dir.x), abs(dir.y)) + reduce);
    dir = clamp(dir * scale, vec2(-SPAN_MAX), vec2(SPAN_MAX)) * u_texel;
    vec3 a = 0.5 * (texture(u_image, v_uv + dir * (1.0 / 3.0 - 0.5)).rgb
                  + texture(u_image, v_uv + dir * (2.0 / 3.0 - 0.5)).rgb);
    vec3 b = a * 0.5 + 0.25 * (texture(u_image, v_uv - dir * 0.5).rgb
                             + texture(u_image, v_uv + dir * 0.5).rgb);
    float lb = dot(b, LUMA);
    f_color = vec4((lb < lo || lb > hi) ? a : b, 1.0);
}
