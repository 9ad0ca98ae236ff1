#version 330 core
// Ground grid (minor lines every u_cell metres, major ones every 1 m, antialiased with
// screen-space derivatives), a soft contact shadow, and a fade into the background with
// distance from the view target. Kept lean: on llvmpipe this runs for most of the pixels.
//
// CONTACT_SHADOW 0 leaves the shadow tap out: the desktop renderer draws the ground as the
// shadow's square (with the tap) and the ring around it (without), because a software
// rasterizer runs both sides of a branch and the tap is the dearest part of the shader. The
// web page draws one quad with the default.
#ifndef CONTACT_SHADOW
#define CONTACT_SHADOW 1
#endif
uniform vec3 u_base;          // floor colour
uniform vec3 u_line;          // grid line colour
uniform vec3 u_background;    // what the ground fades into
uniform float u_cell;         // minor grid spacing, metres
uniform vec2 u_fade_center;   // x, z
uniform float u_fade_radius;  // metres
uniform sampler2D u_shadow;   // contact-shadow coverage (1 = touching), soft-edged already
uniform float u_shadow_strength;

in vec3 v_world;
in vec2 v_shadow_uv;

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
#if CONTACT_SHADOW
    if (u_shadow_strength > 0.0 && all(greaterThan(v_shadow_uv, vec2(0.0))) && all(lessThan(v_shadow_uv, vec2(1.0)))) {
        color *= 1.0 - u_shadow_strength * texture(u_shadow, v_shadow_uv).r;  // one bilinear tap
    }
#endif
    f_color = vec4(mix(color, u_background, fade), 1.0);
}
