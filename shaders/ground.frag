#version 330 core
// Ground grid (minor lines every u_cell metres, major ones every 1 m, antialiased with
// screen-space derivatives) and a fade into the background with distance from the view
// target. Kept lean: on llvmpipe this runs for most of the pixels. The contact shadow is not
// sampled here: the renderer gathers it in the view's alpha channel first and blends the
// ground with it (viewer/renderer.py _shadow_pass, _draw_ground).
uniform vec3 u_base;          // floor colour
uniform vec3 u_line;          // grid line colour
uniform vec3 u_background;    // what the ground fades into
uniform float u_cell;         // minor grid spacing, metres
uniform vec2 u_fade_center;   // x, z
uniform float u_fade_radius;  // metres

in vec3 v_world;

out vec4 f_color;

// Coverage of grid lines `width` pixels wide (plus AA) at `coord`, whose pixel footprint is `fw`.
float grid_line(vec2 coord, vec2 fw, float width) {
    vec2 g = abs(fract(coord - 0.5) - 0.5) / max(fw, vec2(1e-6));
    return 1.0 - clamp(min(g.x, g.y) - width, 0.0, 1.0);
}

void main() {
    vec2 xz = v_world.xz;
    float fade = smoothstep(u_fade_radius * 0.45, u_fade_radius, length(xz - u_fade_center));

    vec2 fw = fwidth(xz);
    vec2 fw_minor = fw / u_cell;
    float minor = grid_line(xz / u_cell, fw_minor, 0.0);
    float major = grid_line(xz, fw, 0.4);
    // Minor lines fade out where their cells get a few pixels small (no moire far away).
    minor *= 1.0 - smoothstep(0.08, 0.35, max(fw_minor.x, fw_minor.y));
    vec3 color = mix(u_base, u_line, max(minor * 0.22, major * 0.55));
    f_color = vec4(mix(color, u_background, fade), 1.0);
}
