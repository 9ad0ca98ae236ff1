#version 330 core
// Contact-shadow casters drawn from straight above as one quad each (the footprint of the
// inflated capsule or sphere), shaded analytically by shadow_splat.frag: a few triangles a
// caster instead of a tessellated capsule's hundred, which is what a software rasterizer pays
// for. SPHERES: instances are points (a sphere is a capsule whose ends coincide).
#include "frame_data.glsl"

uniform mat4 u_view_proj;     // world -> shadow clip space (orthographic from above)
uniform sampler2D u_points;
uniform float u_radius_scale;
uniform float u_ground_height;  // the splat lies on the ground plane

layout(location = 0) in vec2 in_corner;     // (0 | 1 along the axis, -1 | 1 across it)
#ifdef SPHERES
layout(location = 1) in int in_point;       // per instance: the sphere's centre
#else
layout(location = 1) in ivec2 in_ends;      // per instance: start and end point indices
#endif
layout(location = 2) in float in_radius;    // per instance: metres

out vec2 v_xz;                   // world x, z of this texel
flat out vec3 v_a;               // the caster's ends, world
flat out vec3 v_b;
flat out float v_radius;         // inflated radius, metres

void main() {
#ifdef SPHERES
    vec4 a = fetch_point(u_points, in_point);
    vec4 b = a;
#else
    vec4 a = fetch_point(u_points, in_ends.x);
    vec4 b = fetch_point(u_points, in_ends.y);
#endif
    float r = in_radius * u_radius_scale;
    vec2 axis = b.xz - a.xz;
    float len = length(axis);
    vec2 along = len > 1e-6 ? axis / len : vec2(1.0, 0.0);
    vec2 across = vec2(-along.y, along.x);
    vec2 end = in_corner.x < 0.5 ? a.xz - along * r : b.xz + along * r;
    v_xz = end + across * (in_corner.y * r);
    v_a = a.xyz;
    v_b = b.xyz;
    v_radius = r;
    bool present = a.w > 0.5 && b.w > 0.5;
    gl_Position = present ? u_view_proj * vec4(v_xz.x, u_ground_height, v_xz.y, 1.0) : CULLED;
}
