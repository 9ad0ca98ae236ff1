#version 330 core
// Separable Gaussian blur, one direction per pass (9 taps folded into 5 bilinear fetches).
// Output: r = u_keep's red (the unblurred input, passed through), g = the blur of u_source.
uniform sampler2D u_source;
uniform sampler2D u_keep;
uniform vec2 u_step;  // one texel along the blur direction, in uv units

in vec2 v_uv;

out vec4 f_color;

void main() {
    // Weights and offsets of a 9-tap Gaussian (sigma ~ 2 texels) merged pairwise so that
    // linear filtering reads two texels per fetch.
    float w0 = 0.2270270270;
    vec2 w = vec2(0.3162162162, 0.0702702703);
    vec2 o = vec2(1.3846153846, 3.2307692308);
    float sum = texture(u_source, v_uv).r * w0;
    sum += texture(u_source, v_uv + u_step * o.x).r * w.x;
    sum += texture(u_source, v_uv - u_step * o.x).r * w.x;
    sum += texture(u_source, v_uv + u_step * o.y).r * w.y;
    sum += texture(u_source, v_uv - u_step * o.y).r * w.y;
    f_color = vec4(texture(u_keep, v_uv).r, sum, 0.0, 1.0);
}
