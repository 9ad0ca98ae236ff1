#version 330 core
// Instanced capsules between two points of the same frame: bones (parent -> child joint),
// line sets (target -> predicted joint), axes. The unit capsule's vertices carry an offset
// on the unit sphere (y along the axis) and t = 0 (start cap) or 1 (end cap).
#include "frame_data.glsl"

uniform mat4 u_view_proj;
uniform sampler2D u_points;
uniform float u_radius_scale;
// Colour by length: when u_ramp_length > 0, segments are coloured green -> yellow -> red
// as their length goes 0 -> u_ramp_length metres (error vectors); else by in_color.
uniform float u_ramp_length;

layout(location = 0) in vec3 in_offset;     // unit-sphere offset, +y along the segment
layout(location = 1) in float in_t;         // 0 at the start point, 1 at the end point
layout(location = 2) in ivec2 in_ends;      // per instance: start and end point indices
layout(location = 3) in vec4 in_color;      // per instance: RGBA
layout(location = 4) in float in_radius;    // per instance: metres

out vec3 v_world;
out vec3 v_normal;
out vec4 v_color;

vec3 ramp(float x) {
    x = clamp(x, 0.0, 1.0);
    return x < 0.5 ? mix(vec3(0.20, 0.75, 0.35), vec3(0.98, 0.80, 0.20), x * 2.0)
                   : mix(vec3(0.98, 0.80, 0.20), vec3(0.90, 0.20, 0.18), x * 2.0 - 1.0);
}

void main() {
    vec4 a = fetch_point(u_points, in_ends.x);
    vec4 b = fetch_point(u_points, in_ends.y);
    vec3 axis = b.xyz - a.xyz;
    float len = length(axis);
    vec3 y = len > 1e-6 ? axis / len : vec3(0.0, 1.0, 0.0);
    vec3 helper = abs(y.y) < 0.9 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0);
    vec3 x = normalize(cross(helper, y));
    vec3 z = cross(x, y);
    mat3 frame = mat3(x, y, z);
    v_normal = frame * in_offset;
    v_color = u_ramp_length > 0.0 ? vec4(ramp(len / u_ramp_length), in_color.a) : in_color;
    v_world = mix(a.xyz, b.xyz, in_t) + frame * in_offset * in_radius * u_radius_scale;
    bool present = a.w > 0.5 && b.w > 0.5;
    gl_Position = present ? u_view_proj * vec4(v_world, 1.0) : CULLED;
}
