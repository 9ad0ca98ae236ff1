// Shared lighting: a sky/ground hemisphere ambient, a key light that follows the camera
// (from its upper left, so whatever the viewpoint the lit side faces the viewer) and a
// soft specular. Colours are sRGB-ish and the maths is kept simple on purpose.
uniform vec3 u_eye;       // camera position, world metres
uniform vec3 u_key_dir;   // unit vector towards the key light, world (up-left behind the camera)

vec3 shade(vec3 base, vec3 normal, vec3 world) {
    vec3 n = normalize(normal);
    vec3 to_eye = normalize(u_eye - world);
    if (dot(n, to_eye) < 0.0) n = -n;  // two-sided: open meshes and thin parts stay lit
    vec3 key = u_key_dir;
    float hemi = 0.5 + 0.5 * n.y;
    vec3 ambient = mix(vec3(0.30, 0.28, 0.26), vec3(0.50, 0.53, 0.58), hemi);
    float diffuse = max(dot(n, key), 0.0);
    vec3 h = normalize(key + to_eye);
    // x^40 by squaring (x^32 * x^8): six multiplies instead of pow's exp2(40 log2 x), which a
    // software rasterizer evaluates with polynomials for every pixel.
    float s1 = max(dot(n, h), 0.0);
    float s2 = s1 * s1;
    float s8 = s2 * s2;
    s8 *= s8;
    float s32 = s8 * s8;
    s32 *= s32;
    float spec = s32 * s8 * 0.18;
    float facing = 1.0 - max(dot(n, to_eye), 0.0);
    float rim = facing * facing * facing * 0.12;
    return base * (ambient + 0.62 * diffuse) + vec3(spec + rim);
}
