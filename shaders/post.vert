#version 330
// The window as one quad (two triangles, from gl_VertexID) with texture coordinates: a
// software rasteriser recognises the rectangle and takes its fast 2D path for the copy.
// u_rect: the texture rectangle drawn, offset (xy) and size (zw) in texture coordinates.
uniform vec4 u_rect;
out vec2 v_uv;

const vec2 CORNERS[6] = vec2[6](vec2(-1.0, -1.0), vec2(1.0, -1.0), vec2(1.0, 1.0),
                                vec2(-1.0, -1.0), vec2(1.0, 1.0), vec2(-1.0, 1.0));

void main() {
    vec2 pos = CORNERS[gl_VertexID];
    v_uv = u_rect.xy + (pos * 0.5 + 0.5) * u_rect.zw;
    gl_Position = vec4(pos, 0.0, 1.0);
}
