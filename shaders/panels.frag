#version 330
// imgui's shading: vertex colour times its texture (the font atlas), premultiplied by its
// alpha, so the layer blends with (ONE, ONE_MINUS_SRC_ALPHA) on every channel: the form a
// software rasteriser's 8-bit fast path can take.
uniform sampler2D u_texture;

in vec2 v_uv;
in vec4 v_color;
out vec4 f_color;

void main() {
    vec4 c = v_color * texture(u_texture, v_uv);
    f_color = vec4(c.rgb * c.a, c.a);
}
