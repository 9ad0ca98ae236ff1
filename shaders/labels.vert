#version 330 core
// Text labels: one instanced quad per character, placed in pixels next to a point of the
// current frame (read from the per-frame texture), always facing the screen, drawn on top.
#include "frame_data.glsl"

uniform mat4 u_view_proj;
uniform sampler2D u_points;
uniform vec2 u_viewport_size;  // pixels
uniform vec2 u_atlas_size;     // pixels

layout(location = 0) in vec2 in_corner;  // (0, 0) top-left .. (1, 1) bottom-right
layout(location = 1) in int in_point;    // per character: the anchor point
layout(location = 2) in vec2 in_offset;  // per character: anchor -> glyph's top-left, pixels, y down
layout(location = 3) in vec4 in_glyph;   // per character: atlas rectangle x, y, w, h in pixels

out vec2 v_uv;

void main() {
    vec4 p = fetch_point(u_points, in_point);
    vec4 clip = u_view_proj * vec4(p.xyz, 1.0);
    if (p.w < 0.5 || clip.w <= 0.0) {
        gl_Position = CULLED;
        v_uv = vec2(0.0);
        return;
    }
    vec2 anchor = floor((clip.xy / clip.w * 0.5 + 0.5) * u_viewport_size);  // whole pixels: crisp text
    vec2 local = in_offset + in_corner * in_glyph.zw;
    vec2 px = anchor + vec2(local.x, -local.y);
    gl_Position = vec4(px / u_viewport_size * 2.0 - 1.0, 0.0, 1.0);
    v_uv = (in_glyph.xy + in_corner * in_glyph.zw) / u_atlas_size;
}
