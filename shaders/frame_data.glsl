// Per-frame data lives in 2D float textures uploaded once (see viewer/gpu_data.py). Every
// frame's texels sit side by side in one row (several frames per row), so the CPU passes the
// current frame's first texel as `u_origin` and a shader reads item i's k-th texel at
// u_origin + (i * texels_per_item + k, 0): no per-vertex integer division, and texelFetch
// on a 2D texture is GLSL 3.30 and GLSL ES 3.00 alike (no samplerBuffer).
uniform ivec2 u_origin;  // texel of the current frame's first item

vec4 fetch_texel(sampler2D data, int offset) {
    return texelFetch(data, u_origin + ivec2(offset, 0), 0);
}

// A point of the current frame: xyz in metres, w = 1 when present, 0 when missing.
vec4 fetch_point(sampler2D data, int point) {
    return fetch_texel(data, point);
}

// A position far outside the clip volume: what a vertex of a missing item is sent to.
const vec4 CULLED = vec4(2.0, 2.0, 2.0, 1.0);
