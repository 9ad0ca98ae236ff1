// The binary messages the page receives, decoded into typed arrays ready for the GPU:
// a motion (viewer/web/motion_codec.py), the body model (viewer/web/body_codec.py) and the
// desktop's unit meshes (viewer/web/page_data.py primitives). Each layout is documented in
// its Python module; Python's decode() is the reference this follows.

const MISSING = 65535;
const FLAG_SKINNED = 1;

/** Undo motion_codec's planar delta coding: `channels` runs of `frames` uint16 deltas ->
 * (frames, channels) values in frame-major order (a Uint16Array). */
function undoPlanarDelta(buffer, at, frames, channels) {
  const delta = new Uint16Array(buffer, at, frames * channels);
  const out = new Uint16Array(frames * channels);
  for (let c = 0; c < channels; c++) {
    let v = 0;
    for (let t = 0, i = c * frames; t < frames; t++, i++) {
      v = (v + delta[i]) & 0xffff;
      out[t * channels + c] = v;
    }
  }
  return out;
}

/** A motion message. Returns sizes, colours, bounds, `points` (frames x joints RGBA32F texels:
 * xyz, w = 1 present / 0 missing) and, for a skinned body, `skin`: betas, rest joints and
 * `transforms` (frames x joints x 3 RGBA32F texels: the rows of [R | J - R rest], as
 * viewer/body.py joint_transforms and the data texture of viewer/draw_mesh.py lay them out);
 * a body's joints are chained from its root and local rotations (motion_codec.PageSkin.world). */
export function decodeMotion(buffer) {
  const view = new DataView(buffer);
  const magic = String.fromCharCode(...new Uint8Array(buffer, 0, 4));
  if (magic !== "MSMO" || view.getUint16(4, true) !== 2) throw new Error("not a motion message (version 2)");
  const flags = view.getUint16(6, true);
  const frames = view.getUint32(8, true), joints = view.getUint16(12, true), bones = view.getUint16(14, true);
  const f = (o) => view.getFloat32(o, true);
  const vec = (o) => [f(o), f(o + 4), f(o + 8)];
  const m = {
    frames, joints, bones, fps: f(16), ground: f(20), jointRadius: f(24), boneRadius: f(28),
    lo: vec(32), hi: vec(44), skeletonJoints: view.getUint16(80, true),
  };
  const origin = vec(56), step = vec(68), betaCount = view.getUint16(82, true);
  m.bodyId = Array.from(new Uint8Array(buffer, 84, 8), (b) => b.toString(16).padStart(2, "0")).join("");
  let at = 92;
  m.boneEnds = new Uint16Array(buffer.slice(at, at + 4 * bones)); at += 4 * bones;
  m.jointColors = new Uint8Array(buffer.slice(at, at + 4 * joints)); at += 4 * joints;
  m.boneColors = new Uint8Array(buffer.slice(at, at + 4 * bones)); at += 4 * bones;
  const skinned = Boolean(flags & FLAG_SKINNED), columns = skinned ? 1 : joints;  // a body: its root only
  const q = undoPlanarDelta(buffer, at, frames, 3 * columns); at += 6 * frames * columns;
  const n = frames * joints;
  const points = new Float32Array(4 * n);
  for (let t = 0; t < frames; t++) {
    for (let c = 0; c < columns; c++) {
      const i = t * columns + c, o = 4 * (t * joints + c);
      const a = q[3 * i], b = q[3 * i + 1], d = q[3 * i + 2];
      if (a === MISSING || b === MISSING || d === MISSING) continue;  // stays (0, 0, 0, 0): missing
      points[o] = origin[0] + a * step[0];
      points[o + 1] = origin[1] + b * step[1];
      points[o + 2] = origin[2] + d * step[2];
      points[o + 3] = 1.0;
    }
  }
  m.points = points;
  m.skin = null;
  if (skinned) {
    const parents = new Int16Array(buffer.slice(at, at + 2 * joints)); at += 2 * joints;
    const betas = new Float32Array(buffer.slice(at, at + 4 * betaCount)); at += 4 * betaCount;
    const rest = new Float32Array(buffer.slice(at, at + 12 * joints)); at += 12 * joints;
    const rq = new Int16Array(undoPlanarDelta(buffer, at, frames, 4 * joints).buffer);
    const world = new Float64Array(9 * joints);  // this frame's world rotations, row-major
    const transforms = new Float32Array(12 * n);
    for (let t = 0; t < frames; t++) {
      for (let j = 0; j < joints; j++) {
        const i = t * joints + j, s = 1 / 32767;
        // roma.unitquat_to_rotmat (x, y, z, w), normalised first (the int16 rounding)
        const x0 = rq[4 * i] * s, y0 = rq[4 * i + 1] * s, z0 = rq[4 * i + 2] * s, w0 = rq[4 * i + 3] * s;
        const l = Math.hypot(x0, y0, z0, w0) || 1, x = x0 / l, y = y0 / l, z = z0 / l, w = w0 / l;
        const r = [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
          2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
          2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)];
        const p = parents[j], o = 4 * i;
        if (p < 0) {
          for (let k = 0; k < 9; k++) world[9 * j + k] = r[k];
        } else {  // the body model's forward kinematics: R_j = R_parent r_j, J_j = J_parent + R_parent (rest_j - rest_parent)
          const P = 9 * p, op = 4 * (t * joints + p);
          for (let row = 0; row < 3; row++) {
            for (let col = 0; col < 3; col++) {
              world[9 * j + 3 * row + col] = world[P + 3 * row] * r[col] + world[P + 3 * row + 1] * r[3 + col] + world[P + 3 * row + 2] * r[6 + col];
            }
          }
          const dx = rest[3 * j] - rest[3 * p], dy = rest[3 * j + 1] - rest[3 * p + 1], dz = rest[3 * j + 2] - rest[3 * p + 2];
          for (let row = 0; row < 3; row++) {
            points[o + row] = points[op + row] + world[P + 3 * row] * dx + world[P + 3 * row + 1] * dy + world[P + 3 * row + 2] * dz;
          }
          points[o + 3] = points[op + 3];
        }
        // the skinning transform's rows: [R | J - R rest]
        const R = 9 * j, rx = rest[3 * j], ry = rest[3 * j + 1], rz = rest[3 * j + 2];
        for (let row = 0; row < 3; row++) {
          const to = 12 * i + 4 * row, a = world[R + 3 * row], b = world[R + 3 * row + 1], c = world[R + 3 * row + 2];
          transforms[to] = a; transforms[to + 1] = b; transforms[to + 2] = c;
          transforms[to + 3] = points[o + row] - (a * rx + b * ry + c * rz);
        }
      }
    }
    m.skin = { betas, rest, transforms };
  }
  return m;
}

/** The body message: template, faces, skin joints and weights, shape directions. */
export function decodeBody(buffer) {
  const view = new DataView(buffer);
  const magic = String.fromCharCode(...new Uint8Array(buffer, 0, 4));
  if (magic !== "MSBD" || view.getUint16(4, true) !== 1) throw new Error("not a body message");
  const flags = view.getUint16(6, true), V = view.getUint32(8, true), F = view.getUint32(12, true);
  const J = view.getUint16(16, true), S = view.getUint16(18, true);
  let at = 20;
  const take = (Type, count, size) => { const a = new Type(buffer.slice(at, at + count * size)); at += count * size; return a; };
  const scale = take(Float32Array, S, 4);
  const parents = take(Int16Array, J, 2);
  const template = take(Float32Array, 3 * V, 4);
  const faces = flags & 1 ? take(Uint32Array, 3 * F, 4) : take(Uint16Array, 3 * F, 2);
  const skinJoints = take(Uint8Array, 4 * V, 1);
  const skinWeights = take(Uint16Array, 4 * V, 2);  // x 65535: a normalised vertex attribute
  const shapedirs = take(Int16Array, S * 3 * V, 2);  // direction-major: direction s's (V, 3) block
  return { V, F, J, S, scale, parents, template, faces, skinJoints, skinWeights, shapedirs, clockwise: Boolean(flags & 2) };
}

/** (3V) rest vertices of a body shaped by `betas` (BodyModel.shaped_vertices). */
export function shapedVertices(body, betas) {
  const out = Float32Array.from(body.template);
  for (let s = 0; s < Math.min(body.S, betas.length); s++) {
    const k = betas[s] * body.scale[s];
    if (!k) continue;
    const dirs = body.shapedirs.subarray(s * 3 * body.V, (s + 1) * 3 * body.V);
    for (let i = 0; i < dirs.length; i++) out[i] += k * dirs[i];
  }
  return out;
}

/** (3V) area-weighted unit vertex normals (viewer/gpu_data.py vertex_normals). */
export function vertexNormals(vertices, faces) {
  const n = new Float64Array(vertices.length);
  for (let i = 0; i < faces.length; i += 3) {
    const a = 3 * faces[i], b = 3 * faces[i + 1], c = 3 * faces[i + 2];
    const ux = vertices[b] - vertices[a], uy = vertices[b + 1] - vertices[a + 1], uz = vertices[b + 2] - vertices[a + 2];
    const vx = vertices[c] - vertices[a], vy = vertices[c + 1] - vertices[a + 1], vz = vertices[c + 2] - vertices[a + 2];
    const nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    for (const k of [a, b, c]) { n[k] += nx; n[k + 1] += ny; n[k + 2] += nz; }
  }
  const out = new Float32Array(vertices.length);
  for (let i = 0; i < n.length; i += 3) {
    const l = Math.max(Math.hypot(n[i], n[i + 1], n[i + 2]), 1e-12);
    out[i] = n[i] / l; out[i + 1] = n[i + 1] / l; out[i + 2] = n[i + 2] / l;
  }
  return out;
}

/** /api/primitives: the desktop's unit sphere, capsule and shadow-splat quad (viewer/gpu_data.py). */
export function decodePrimitives(buf) {
  const c = new Uint32Array(buf, 0, 6);
  let at = 24;
  const take = (Type, n) => { const a = new Type(buf.slice(at, at + n * 4)); at += n * 4; return a; };
  return {
    sphere: { positions: take(Float32Array, 3 * c[0]), indices: take(Uint32Array, c[1]) },
    capsule: { offsets: take(Float32Array, 3 * c[2]), t: take(Float32Array, c[2]), indices: take(Uint32Array, c[3]) },
    splat: { corners: take(Float32Array, 2 * c[4]), indices: take(Uint32Array, c[5]) },
  };
}
