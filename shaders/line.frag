#version 330
in vec4 f_line_color;
in float f_across;
out vec4 f_color;

void main() {
    // Soft edge across the line for anti-aliasing.
    float edge = 1.0 - smoothstep(0.6, 1.0, abs(f_across));
    f_color = vec4(f_line_color.rgb, f_line_color.a * edge);
}
