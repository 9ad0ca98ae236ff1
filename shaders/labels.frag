#version 330 core
// Glyph atlas: red = the letter's coverage, green = its 1-pixel outline's coverage.
uniform sampler2D u_atlas;
uniform vec4 u_color;

in vec2 v_uv;

out vec4 f_color;

void main() {
    vec2 a = texture(u_atlas, v_uv).rg;
    float alpha = max(a.r, a.g);
    if (alpha < 0.02) discard;
    vec3 rgb = mix(vec3(0.08, 0.09, 0.11), u_color.rgb, a.r / max(alpha, 1e-4));
    f_color = vec4(rgb, alpha * u_color.a);
}
