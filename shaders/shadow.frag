#version 330 core
// Soft contact shadow, pass 1: casters drawn from straight above into a small texture with
// MAX blending; each texel keeps how close to the ground the body is over it (1 = touching).
uniform float u_ground_height;
uniform float u_falloff;   // metres over which the shadow fades with height

in vec3 v_world;

out vec4 f_color;

void main() {
    float h = max(v_world.y - u_ground_height, 0.0);
    f_color = vec4(exp(-h / u_falloff), 0.0, 0.0, 1.0);
}
