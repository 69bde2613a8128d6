#version 330
// Shadow pass: instanced parts into the sun's depth map.
uniform mat4 u_light_vp;

in vec3 in_position;
in mat4 in_model;

void main() {
    gl_Position = u_light_vp * (in_model * vec4(in_position, 1.0));
}
