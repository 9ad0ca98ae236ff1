#version 330 core
// Contact shadow of one caster, analytically (see shadow_splat.vert): the capsule is the union
// of spheres of radius r along the segment a-b; over this texel its lowest and highest
// surface points are the lowest and highest of those spheres' (sampled along the segment).
// Each surface point gives what shadow.frag gives a fragment there -- the surface's upward
// facing squared times the fade with height -- and the larger is kept (MAX blending across
// casters, as there).
uniform float u_ground_height;
uniform float u_falloff;   // metres over which the shadow fades with height

in vec2 v_xz;
flat in vec3 v_a;
flat in vec3 v_b;
flat in float v_radius;

out vec4 f_color;

const int SAMPLES = 12;

void main() {
    float r2 = v_radius * v_radius;
    float lowest = 1e9, low_facing = 0.0;
    float highest = -1e9, high_facing = 0.0;
    for (int i = 0; i <= SAMPLES; ++i) {
        vec3 c = mix(v_a, v_b, float(i) / float(SAMPLES));
        vec2 d = v_xz - c.xz;
        float half_chord2 = r2 - dot(d, d);
        if (half_chord2 <= 0.0) continue;
        float half_chord = sqrt(half_chord2);
        float facing2 = half_chord2 / r2;  // (normal.y)^2 on this sphere over the texel
        if (c.y - half_chord < lowest) { lowest = c.y - half_chord; low_facing = facing2; }
        if (c.y + half_chord > highest) { highest = c.y + half_chord; high_facing = facing2; }
    }
    float low = low_facing * exp(-max(lowest - u_ground_height, 0.0) / u_falloff);
    float high = high_facing * exp(-max(highest - u_ground_height, 0.0) / u_falloff);
    f_color = vec4(max(low, high), 0.0, 0.0, 1.0);
}
