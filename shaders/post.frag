#version 330
// The 3D view's colour scaled to the window, bilinear (one tap: cheap on a software
// rasteriser, where each texture tap costs about as much as a simple pass).
uniform sampler2D u_image;

in vec2 v_uv;
out vec4 f_color;

void main() {
    f_color = vec4(texture(u_image, v_uv).rgb, 1.0);
}
