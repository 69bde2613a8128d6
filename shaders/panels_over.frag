#version 330
// The panels' texture (premultiplied alpha, nearest, pixel for pixel) blended over the
// window; a plain texture copy, so llvmpipe's fast 2D path takes it too.
uniform sampler2D u_panels;

in vec2 v_uv;
out vec4 f_color;

void main() {
    f_color = texture(u_panels, v_uv);
}
