#version 330 core
// Dear ImGui draw lists: positions in display pixels (origin top-left), texture
// coordinates into the UI's textures, and a per-vertex colour (4 x u8, normalised on input).
uniform mat4 u_projection;

in vec2 in_pos;
in vec2 in_uv;
in vec4 in_color;

out vec2 v_uv;
out vec4 v_color;

void main() {
    v_uv = in_uv;
    v_color = in_color;
    gl_Position = u_projection * vec4(in_pos, 0.0, 1.0);
}
