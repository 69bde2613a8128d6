#version 330
// The 3D view's colour scaled to the window, bilinear: one tap, the form of a blit that
// llvmpipe runs on its fast 2D path (a rectangle, a BGRA texture, no depth buffer). The
// texture goes out as it is (its alpha is not shown): Mesa's fast path for the form
// vec4(texture().rgb, 1.0) swaps red and blue on a BGRA texture.
uniform sampler2D u_image;

in vec2 v_uv;
out vec4 f_color;

void main() {
    f_color = texture(u_image, v_uv);
}
