#version 330 core
// (The web page's caster shader, on tessellated spheres and capsules; the desktop renderer
// draws each caster as one quad shaded analytically to the same values: shadow_splat.*)
// Soft contact shadow: casters (spheres and capsules, the body mesh's bone capsules) are
// drawn from straight above into a small texture with MAX blending, inflated by the
// renderer. Each texel keeps how close to the ground the body is over it (1 = touching);
// the edges fade with the surface's slope as seen from above, so no blur pass is needed.
uniform float u_ground_height;
uniform float u_falloff;   // metres over which the shadow fades with height

in vec3 v_world;
in vec3 v_normal;

out vec4 f_color;

void main() {
    float h = max(v_world.y - u_ground_height, 0.0);
    float facing_up = clamp(abs(normalize(v_normal).y), 0.0, 1.0);  // 1 in the middle, 0 at the rim
    f_color = vec4(facing_up * facing_up * exp(-h / u_falloff), 0.0, 0.0, 1.0);
}
