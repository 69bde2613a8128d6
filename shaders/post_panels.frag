#version 330
// The 3D view scaled to the window (bilinear) under the panels' texture (premultiplied
// alpha, pixel for pixel): the scale-up and the panels in one pass. Under an opaque panel
// the view is not sampled at all.
uniform sampler2D u_image;
uniform sampler2D u_panels;

in vec2 v_uv;
out vec4 f_color;

void main() {
    vec4 panel = texelFetch(u_panels, ivec2(gl_FragCoord.xy), 0);
    vec3 color = panel.rgb;
    if (panel.a < 0.998) {
        color += (1.0 - panel.a) * textureLod(u_image, v_uv, 0.0).rgb;
    }
    f_color = vec4(color, 1.0);
}
