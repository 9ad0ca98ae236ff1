#version 330 core
// Ground grid (minor lines every u_cell metres, major ones every 1 m, antialiased with
// screen-space derivatives), a soft contact shadow sampled from the shadow texture, and a
// fade into the background with distance from the view target.
uniform vec3 u_base;          // tile colour
uniform vec3 u_line;          // grid line colour
uniform vec3 u_background;    // what the ground fades into
uniform float u_cell;         // minor grid spacing, metres
uniform vec2 u_fade_center;   // x, z
uniform float u_fade_radius;  // metres
uniform sampler2D u_shadow;   // contact-shadow coverage, 1 = body touching the ground
uniform mat4 u_shadow_proj;   // world -> shadow texture clip space
uniform float u_shadow_strength;

in vec3 v_world;

out vec4 f_color;

float grid_line(vec2 coord, float width) {
    vec2 d = fwidth(coord);
    vec2 g = abs(fract(coord - 0.5) - 0.5) / max(d, vec2(1e-6));
    return 1.0 - clamp(min(g.x, g.y) - width, 0.0, 1.0);
}

float contact_shadow() {
    vec4 c = u_shadow_proj * vec4(v_world, 1.0);
    vec2 uv = c.xy * 0.5 + 0.5;
    if (any(lessThan(uv, vec2(0.0))) || any(greaterThan(uv, vec2(1.0)))) return 0.0;
    vec2 texel = 1.0 / vec2(textureSize(u_shadow, 0));
    // Two 12-tap disc blurs (golden-angle spiral): a tight core where the body touches the
    // ground and a wide, faint penumbra around it; no extra pass needed.
    float tight = 0.0;
    float wide = 0.0;
    for (int i = 0; i < 12; ++i) {
        float a = float(i) * 2.39996;
        vec2 dir = vec2(cos(a), sin(a)) * sqrt((float(i) + 0.5) / 12.0);
        tight += texture(u_shadow, uv + texel * 3.0 * dir).r;
        wide += texture(u_shadow, uv + texel * 14.0 * dir).r;
    }
    return min(1.0, (0.8 * tight + 0.9 * wide) / 12.0);
}

void main() {
    vec2 xz = v_world.xz;
    vec2 minor_coord = xz / u_cell;
    float minor = grid_line(minor_coord, 0.0);
    float major = grid_line(xz, 0.4);
    // Minor lines fade out where their cells get a few pixels small (no moire far away).
    float density = max(fwidth(minor_coord).x, fwidth(minor_coord).y);
    minor *= 1.0 - smoothstep(0.08, 0.35, density);
    vec3 color = u_base;
    // A faint checker of 1 m tiles so motion over the floor reads even where lines thin out.
    vec2 cell = floor(xz);
    color *= mix(1.0, 0.975, mod(cell.x + cell.y, 2.0));
    color = mix(color, u_line, max(minor * 0.22, major * 0.55));
    if (u_shadow_strength > 0.0) color *= 1.0 - u_shadow_strength * contact_shadow();
    float dist = length(xz - u_fade_center);
    float fade = smoothstep(u_fade_radius * 0.45, u_fade_radius, dist);
    f_color = vec4(mix(color, u_background, fade), 1.0);
}
