#version 330 core
// ImGui's colours are straight (not premultiplied) alpha; blending is SRC_ALPHA, ONE_MINUS_SRC_ALPHA.
uniform sampler2D u_texture;

in vec2 v_uv;
in vec4 v_color;

out vec4 f_color;

void main() {
    f_color = v_color * texture(u_texture, v_uv);
}
