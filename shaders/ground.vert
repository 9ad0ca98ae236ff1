#version 330 core
// The ground: one quad at y = u_height centred under the view target, as large as the
// distance at which it has faded into the background.
uniform mat4 u_view_proj;
uniform vec2 u_center;       // world x, z
uniform float u_extent;      // half size, metres
uniform float u_height;      // ground height, metres

layout(location = 0) in vec2 in_corner;  // (-1, -1) .. (1, 1)

out vec3 v_world;

void main() {
    v_world = vec3(u_center.x + in_corner.x * u_extent, u_height, u_center.y + in_corner.y * u_extent);
    gl_Position = u_view_proj * vec4(v_world, 1.0);
}
