#version 330 core
// Fragment stage of the skinned body mesh: one colour for the whole mesh (a uniform, so the
// triangles carry no colour varyings: on a software rasterizer every varying costs setup work
// for each of the mesh's small triangles), lit like spheres and capsules (lit.frag).
#include "lighting.glsl"

uniform vec4 u_color;

in vec3 v_world;
in vec3 v_normal;

out vec4 f_color;

void main() {
    f_color = vec4(shade(u_color.rgb, v_normal, v_world), u_color.a);
}
