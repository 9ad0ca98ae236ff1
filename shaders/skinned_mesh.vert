#version 330 core
// Linear blend skinning on the GPU. The rest vertices (already shaped by the betas), their
// top-4 joint weights, and every frame's per-joint affine transforms [R | t] (three texels a
// joint: the rows of the 3x4 matrix) are uploaded once; the frame is a uniform (u_origin).
// The colour is a uniform of the fragment stage (mesh.frag), not a varying.
#include "frame_data.glsl"

uniform mat4 u_view_proj;
uniform sampler2D u_transforms;

layout(location = 0) in vec3 in_position;  // shaped rest vertex, metres
layout(location = 1) in vec3 in_normal;    // rest normal
layout(location = 2) in ivec4 in_joints;   // the 4 joints with the largest skin weights
layout(location = 3) in vec4 in_weights;   // their weights, summing to 1

out vec3 v_world;
out vec3 v_normal;

void main() {
    mat3x4 blended = mat3x4(0.0);
    for (int k = 0; k < 4; ++k) {
        int base = in_joints[k] * 3;
        blended += in_weights[k] * mat3x4(fetch_texel(u_transforms, base),
                                          fetch_texel(u_transforms, base + 1),
                                          fetch_texel(u_transforms, base + 2));
    }
    // blended's columns are the matrix rows: p' = row_i . (p, 1)
    vec4 p = vec4(in_position, 1.0);
    v_world = p * blended;
    v_normal = vec4(in_normal, 0.0) * blended;
    gl_Position = u_view_proj * vec4(v_world, 1.0);
}
