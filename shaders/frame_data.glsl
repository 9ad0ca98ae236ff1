// Per-frame data lives in 2D float textures uploaded once (see viewer/gpu_data.py).
// Item k of frame f (each item `texels` RGBA32F texels wide) starts at texel
// (f * items_per_frame + k) * texels, laid out row by row in a texture of any width.
// texelFetch on a 2D texture is GLSL 3.30 and GLSL ES 3.00 alike (no samplerBuffer).
vec4 fetch_texel(sampler2D data, int index) {
    int width = textureSize(data, 0).x;
    return texelFetch(data, ivec2(index % width, index / width), 0);
}

// A point of frame `frame`: xyz in metres, w = 1 when present, 0 when missing (NaN in the data).
vec4 fetch_point(sampler2D data, int frame, int points_per_frame, int point) {
    return fetch_texel(data, frame * points_per_frame + point);
}

// A position far outside the clip volume: what a vertex of a missing item is sent to.
const vec4 CULLED = vec4(2.0, 2.0, 2.0, 1.0);
