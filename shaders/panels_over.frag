#version 330
// The panels' texture (premultiplied alpha) blended over the window, pixel for pixel.
uniform sampler2D u_panels;

out vec4 f_color;

void main() {
    f_color = texelFetch(u_panels, ivec2(gl_FragCoord.xy), 0);
}
