#version 330 core
// Instanced spheres: joints of a skeleton, marker sets. One instance per point; the point's
// position is read from the per-frame texture, so changing frame is one uniform.
#include "frame_data.glsl"

uniform mat4 u_view_proj;
uniform sampler2D u_points;
uniform float u_radius_scale;

layout(location = 0) in vec3 in_position;   // unit sphere vertex (also its normal)
layout(location = 1) in int in_point;       // per instance: which point of the frame
layout(location = 2) in vec4 in_color;      // per instance: RGBA
layout(location = 3) in float in_radius;    // per instance: metres

out vec3 v_world;
out vec3 v_normal;
out vec4 v_color;

void main() {
    vec4 p = fetch_point(u_points, in_point);
    v_normal = in_position;
    v_color = in_color;
    v_world = p.xyz + in_position * in_radius * u_radius_scale;
    gl_Position = p.w > 0.5 ? u_view_proj * vec4(v_world, 1.0) : CULLED;
}
