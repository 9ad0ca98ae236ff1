#version 330 core
// Contact shadow of one caster on the ground under this pixel, analytically (see
// shadow_splat.vert). The capsule is the union of spheres of radius r along the segment a-b.
// Over this point of the ground, three of those spheres are taken: the one centred at the
// segment point nearest in x-z (where the capsule is thickest over the point), and the two
// end spheres (a steep segment, such as a shin, is lowest at its lower end). The lowest and
// the highest of their surface points each give what shadow.frag gives a fragment there --
// the surface's upward facing squared times the fade with height -- and the larger is kept
// (MAX blending across casters). All three vary smoothly over the ground, so the shadow has
// no bands, at any resolution.
uniform float u_ground_height;
uniform float u_falloff;          // metres over which the shadow fades with height
uniform float u_shadow_strength;  // how dark full contact makes the ground

in vec2 v_xz;
flat in vec3 v_a;
flat in vec3 v_b;
flat in float v_radius;

out vec4 f_color;

// Surface of the sphere of radius sqrt(r2) at c over v_xz: half chord^2 (<= 0: not over it).
float half_chord2(vec3 c, float r2) {
    vec2 d = v_xz - c.xz;
    return r2 - dot(d, d);
}

float shade(float height, float facing2) {
    return facing2 * exp(-max(height - u_ground_height, 0.0) / u_falloff);
}

void main() {
    float r2 = v_radius * v_radius;
    vec2 ab = v_b.xz - v_a.xz;
    float len2 = dot(ab, ab);
    float t = len2 > 1e-12 ? clamp(dot(v_xz - v_a.xz, ab) / len2, 0.0, 1.0) : 0.0;
    vec3 centres[3] = vec3[3](mix(v_a, v_b, t), v_a, v_b);
    float best = 0.0;
    for (int i = 0; i < 3; ++i) {
        float h2 = half_chord2(centres[i], r2);
        if (h2 > 0.0) {
            float h = sqrt(h2);
            float facing2 = h2 / r2;  // (normal.y)^2 of this sphere over the point
            best = max(best, max(shade(centres[i].y - h, facing2), shade(centres[i].y + h, facing2)));
        }
    }
    f_color = vec4(0.0, 0.0, 0.0, u_shadow_strength * best);
}
