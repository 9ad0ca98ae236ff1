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
uniform sampler2D u_shadow;       // contact-shadow coverage, 1 = body touching the ground
uniform sampler2D u_shadow_soft;  // the same, blurred wide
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
    // The renderer blurred the coverage already (two passes on a small texture): one
    // bilinear tap each of the sharp core and the wide penumbra.
    float tight = texture(u_shadow, uv).r;
    float wide = texture(u_shadow_soft, uv).r;
    return min(1.0, 0.6 * tight + 1.1 * wide);
}

void main() {
    vec2 xz = v_world.xz;
    float dist = length(xz - u_fade_center);
    float fade = smoothstep(u_fade_radius * 0.45, u_fade_radius, dist);
    if (fade >= 1.0) {  // far away: only the background (saves the grid maths on llvmpipe)
        f_color = vec4(u_background, 1.0);
        return;
    }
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
    f_color = vec4(mix(color, u_background, fade), 1.0);
}
