// WebGL2 drawing for the rating page: the desktop viewer's skeleton renderer
// (viewer/renderer.py + viewer/drawables.py) over the same shaders, which the server
// translates to GLSL ES 3.00 (viewer/web/glsl_es.py) and sends as /api/shaders.
//
// A motion arrives in motion_codec's binary form and is uploaded once: its joints of every
// frame go to an RGBA32F data texture (xyz, w = 1 present / 0 missing), laid out as
// viewer/gpu_data.py DataTexture lays it out for shaders/frame_data.glsl; changing frame is
// one uniform. The layout follows what the shaders ask for: whole frames packed into rows
// and a `u_origin` texel per frame, or (older shaders) one flat run of texels with
// `u_frame` / `u_points_per_frame`.

const DATA_TEXTURE_WIDTH = 4096;  // viewer/gpu_data.py
const SHADOW_SIZE = 128;          // viewer/renderer.py
const DATA_UNIT = 0;
const SHADOW_UNIT = 1;
const SHADOW_SOFT_UNIT = 3;
const KEY_LIGHT_VIEW = [-0.45, 0.65, 0.6];  // viewer/renderer.py: up-left behind the camera
export const BACKGROUND = [0.925, 0.93, 0.945];  // viewer/scene.py Scene.background

// ------------------------------------------------------------------ binary motion
const MISSING = 65535;

/** Decode a motion message (viewer/web/motion_codec.py). Returns typed arrays only. */
export function decodeMotion(buffer) {
  const view = new DataView(buffer);
  const magic = String.fromCharCode(...new Uint8Array(buffer, 0, 4));
  if (magic !== "MSMO" || view.getUint16(4, true) !== 1) throw new Error("not a motion message");
  const frames = view.getUint32(8, true), joints = view.getUint16(12, true), bones = view.getUint16(14, true);
  const f = (o) => view.getFloat32(o, true);
  const vec = (o) => [f(o), f(o + 4), f(o + 8)];
  const m = {
    frames, joints, bones, fps: f(16), ground: f(20), jointRadius: f(24), boneRadius: f(28),
    lo: vec(32), hi: vec(44),
  };
  const origin = vec(56), step = vec(68);
  let at = 80;
  m.boneEnds = new Uint16Array(buffer.slice(at, at + 4 * bones)); at += 4 * bones;
  m.jointColors = new Uint8Array(buffer.slice(at, at + 4 * joints)); at += 4 * joints;
  m.boneColors = new Uint8Array(buffer.slice(at, at + 4 * bones)); at += 4 * bones;
  const q = new Uint16Array(buffer, at, 3 * frames * joints);
  const texels = new Float32Array(4 * frames * joints);
  for (let i = 0, n = frames * joints; i < n; i++) {
    const a = q[3 * i], b = q[3 * i + 1], c = q[3 * i + 2];
    if (a === MISSING || b === MISSING || c === MISSING) continue;  // stays (0, 0, 0, 0): missing
    texels[4 * i] = origin[0] + a * step[0];
    texels[4 * i + 1] = origin[1] + b * step[1];
    texels[4 * i + 2] = origin[2] + c * step[2];
    texels[4 * i + 3] = 1.0;
  }
  m.texels = texels;
  return m;
}

// ------------------------------------------------------------------ maths (column-major)
const norm = (v) => { const l = Math.hypot(v[0], v[1], v[2]) || 1e-12; return [v[0] / l, v[1] / l, v[2] / l]; };
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const rad = (d) => d * Math.PI / 180;

/** Rows of viewer/camera.py look_at: right, up, -forward (world -> view). */
function viewAxes(eye, target, up) {
  const forward = norm([target[0] - eye[0], target[1] - eye[1], target[2] - eye[2]]);
  let right = cross(forward, up);
  if (Math.hypot(...right) < 1e-9) right = cross(forward, [0, 0, -1]);
  right = norm(right);
  return [right, cross(right, forward), [-forward[0], -forward[1], -forward[2]]];
}

function mul(a, b) {  // 4x4 column-major a * b
  const o = new Float32Array(16);
  for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) {
    let s = 0;
    for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
    o[c * 4 + r] = s;
  }
  return o;
}

/** The desktop's orbit camera (viewer/camera.py): target, yaw, pitch, distance, 40 deg fov. */
export class Camera {
  constructor() { this.target = [0, 0.9, 0]; this.yaw = 35; this.pitch = 15; this.distance = 4; this.fovY = 40; }
  get direction() {
    const y = rad(this.yaw), p = rad(this.pitch);
    return [Math.cos(p) * Math.sin(y), Math.sin(p), Math.cos(p) * Math.cos(y)];
  }
  get eye() { const d = this.direction; return [0, 1, 2].map((i) => this.target[i] + this.distance * d[i]); }
  axes() {
    let up = [0, 1, 0];
    if (Math.abs(this.pitch) > 89.5) up = [-Math.sin(rad(this.yaw)), 0, -Math.cos(rad(this.yaw))];
    return viewAxes(this.eye, this.target, up);
  }
  viewMatrix() {
    const [r, u, b] = this.axes(), e = this.eye;
    return new Float32Array([r[0], u[0], b[0], 0, r[1], u[1], b[1], 0, r[2], u[2], b[2], 0,
      -dot(r, e), -dot(u, e), -dot(b, e), 1]);
  }
  projectionMatrix(aspect) {
    const near = Math.max(0.02, 0.02 * this.distance), far = Math.max(60, 30 * this.distance);
    const f = 1 / Math.tan(rad(this.fovY) / 2);
    return new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) / (near - far), -1,
      0, 0, 2 * far * near / (near - far), 0]);
  }
  orbit(dYaw, dPitch) {
    this.yaw = ((this.yaw + dYaw) % 360 + 360) % 360;
    this.pitch = Math.min(89, Math.max(-89, this.pitch + dPitch));
  }
  zoom(factor) { this.distance = Math.min(500, Math.max(0.05, this.distance * factor)); }
  /** viewer/camera.py Camera.frame: aim at the box and back off until every corner fits. */
  frame(lo, hi, aspect, margin = 1.12) {
    this.target = [0, 1, 2].map((i) => (lo[i] + hi[i]) / 2);
    const corners = [];
    for (const x of [lo[0], hi[0]]) for (const y of [lo[1], hi[1]]) for (const z of [lo[2], hi[2]]) corners.push([x, y, z]);
    const axes = this.axes();
    const tanY = Math.tan(rad(this.fovY) / 2) / margin, tanX = tanY * aspect;
    for (let round = 0; round < 4; round++) {
      const local = corners.map((c) => { const d = [c[0] - this.target[0], c[1] - this.target[1], c[2] - this.target[2]]; return axes.map((a) => dot(a, d)); });
      let need = 0.3;
      for (const l of local) need = Math.max(need, l[2] + Math.abs(l[0]) / tanX, l[2] + Math.abs(l[1]) / tanY);
      this.distance = need;
      if (round === 3) break;
      const depth = local.map((l) => this.distance - l[2]);
      if (depth.some((d) => d <= 1e-3)) break;
      const nx = local.map((l, i) => l[0] / (depth[i] * tanX)), ny = local.map((l, i) => l[1] / (depth[i] * tanY));
      const mx = (Math.min(...nx) + Math.max(...nx)) / 2, my = (Math.min(...ny) + Math.max(...ny)) / 2;
      for (let i = 0; i < 3; i++) this.target[i] += this.distance * (mx * tanX * axes[0][i] + my * tanY * axes[1][i]);
    }
  }
}

// ------------------------------------------------------------------ GL plumbing
function compile(gl, type, source, name) {
  const s = gl.createShader(type);
  gl.shaderSource(s, source);
  gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(`${name}: ${gl.getShaderInfoLog(s)}`);
  return s;
}

function link(gl, vsName, fsName, sources) {
  const p = gl.createProgram();
  gl.attachShader(p, compile(gl, gl.VERTEX_SHADER, sources[vsName], vsName));
  gl.attachShader(p, compile(gl, gl.FRAGMENT_SHADER, sources[fsName], fsName));
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(`${vsName} + ${fsName}: ${gl.getProgramInfoLog(p)}`);
  const uniforms = {};
  for (let i = 0, n = gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS); i < n; i++) {
    const info = gl.getActiveUniform(p, i);
    uniforms[info.name] = { loc: gl.getUniformLocation(p, info.name), type: info.type };
  }
  return { program: p, uniforms };
}

function setUniform(gl, prog, name, value) {
  const u = prog.uniforms[name];
  if (!u) return;  // optimised away, as set_uniform in viewer/drawables.py allows
  switch (u.type) {
    case gl.FLOAT: gl.uniform1f(u.loc, value); break;
    case gl.INT: case gl.SAMPLER_2D: gl.uniform1i(u.loc, value); break;
    case gl.INT_VEC2: gl.uniform2iv(u.loc, value); break;
    case gl.FLOAT_VEC2: gl.uniform2fv(u.loc, value); break;
    case gl.FLOAT_VEC3: gl.uniform3fv(u.loc, value); break;
    case gl.FLOAT_VEC4: gl.uniform4fv(u.loc, value); break;
    case gl.FLOAT_MAT3: gl.uniformMatrix3fv(u.loc, false, value); break;
    case gl.FLOAT_MAT4: gl.uniformMatrix4fv(u.loc, false, value); break;
    default: throw new Error(`uniform ${name}: unsupported type ${u.type}`);
  }
}

/** An RGBA32F texture of ``frames`` x ``perFrame`` texels (``texels``: Float32Array, 4 a texel).
 * ``packed``: whole frames side by side in rows (origin(f) = texel of frame f's first item);
 * else one flat run of texels, ``DATA_TEXTURE_WIDTH`` wide. */
function dataTexture(gl, texels, frames, perFrame, packed) {
  let width, rows, padded, origin;
  if (packed) {
    const limit = gl.getParameter(gl.MAX_TEXTURE_SIZE);
    const perRow = Math.max(1, Math.floor(Math.min(DATA_TEXTURE_WIDTH, limit) / perFrame));
    rows = Math.ceil(frames / perRow);
    width = perFrame * Math.min(perRow, frames);
    padded = new Float32Array(width * rows * 4);
    for (let f = 0; f < frames; f++) {
      const at = ((f / perRow | 0) * width + (f % perRow) * perFrame) * 4;
      padded.set(texels.subarray(f * perFrame * 4, (f + 1) * perFrame * 4), at);
    }
    origin = (f) => { const c = Math.min(Math.max(f, 0), frames - 1); return [(c % perRow) * perFrame, c / perRow | 0]; };
  } else {
    const count = Math.max(texels.length / 4, 1);
    width = Math.min(DATA_TEXTURE_WIDTH, count);
    rows = Math.ceil(count / width);
    padded = new Float32Array(width * rows * 4);
    padded.set(texels);
    origin = () => [0, 0];
  }
  const tex = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, tex);
  gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA32F, width, rows, 0, gl.RGBA, gl.FLOAT, padded);
  for (const p of [gl.TEXTURE_MIN_FILTER, gl.TEXTURE_MAG_FILTER]) gl.texParameteri(gl.TEXTURE_2D, p, gl.NEAREST);
  for (const p of [gl.TEXTURE_WRAP_S, gl.TEXTURE_WRAP_T]) gl.texParameteri(gl.TEXTURE_2D, p, gl.CLAMP_TO_EDGE);
  return { tex, origin };
}

function shadowTarget(gl) {
  const tex = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, tex);
  gl.texImage2D(gl.TEXTURE_2D, 0, gl.R8, SHADOW_SIZE, SHADOW_SIZE, 0, gl.RED, gl.UNSIGNED_BYTE, null);
  for (const p of [gl.TEXTURE_MIN_FILTER, gl.TEXTURE_MAG_FILTER]) gl.texParameteri(gl.TEXTURE_2D, p, gl.LINEAR);
  for (const p of [gl.TEXTURE_WRAP_S, gl.TEXTURE_WRAP_T]) gl.texParameteri(gl.TEXTURE_2D, p, gl.CLAMP_TO_EDGE);
  const fbo = gl.createFramebuffer();
  gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
  gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, tex, 0);
  gl.bindFramebuffer(gl.FRAMEBUFFER, null);
  return { tex, fbo };
}

function buffer(gl, target, data) {
  const b = gl.createBuffer();
  gl.bindBuffer(target, b);
  gl.bufferData(target, data, gl.STATIC_DRAW);
  return b;
}

/** Parse /api/primitives: the desktop's unit sphere and capsule (viewer/gpu_data.py). */
export function decodePrimitives(buf) {
  const c = new Uint32Array(buf, 0, 4);
  let at = 16;
  const take = (Type, n) => { const a = new Type(buf.slice(at, at + n * 4)); at += n * 4; return a; };
  return {
    sphere: { positions: take(Float32Array, 3 * c[0]), indices: take(Uint32Array, c[1]) },
    capsule: { offsets: take(Float32Array, 3 * c[2]), t: take(Float32Array, c[2]), indices: take(Uint32Array, c[3]) },
  };
}

// ------------------------------------------------------------------ renderer
/** One canvas: ground with contact shadow, and one skeleton, as viewer/renderer.py draws them. */
export class View {
  constructor(canvas, shaders, primitives) {
    const gl = canvas.getContext("webgl2", { antialias: true, preserveDrawingBuffer: true });
    if (!gl) throw new Error("this browser has no WebGL2");
    this.gl = gl;
    this.canvas = canvas;
    this.camera = new Camera();
    this.programs = {};
    for (const [name, [vs, fs]] of Object.entries(shaders.programs)) this.programs[name] = link(gl, vs, fs, shaders.sources);
    const sp = primitives.sphere, cp = primitives.capsule;
    this.sphere = { pos: buffer(gl, gl.ARRAY_BUFFER, sp.positions), ibo: buffer(gl, gl.ELEMENT_ARRAY_BUFFER, sp.indices), count: sp.indices.length };
    this.capsule = { off: buffer(gl, gl.ARRAY_BUFFER, cp.offsets), t: buffer(gl, gl.ARRAY_BUFFER, cp.t), ibo: buffer(gl, gl.ELEMENT_ARRAY_BUFFER, cp.indices), count: cp.indices.length };
    this.quad = buffer(gl, gl.ARRAY_BUFFER, new Float32Array([-1, -1, 1, -1, -1, 1, 1, 1]));
    this.groundVao = gl.createVertexArray();
    gl.bindVertexArray(this.groundVao);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.quad);
    gl.enableVertexAttribArray(0);
    gl.vertexAttribPointer(0, 2, gl.FLOAT, false, 0, 0);
    gl.bindVertexArray(null);
    // contact shadow: sharp coverage, and (when the ground samples one) its separable blur
    this.shadow = { sharp: shadowTarget(gl) };
    if (this.programs.blur) {
      this.shadow.temp = shadowTarget(gl);
      this.shadow.soft = shadowTarget(gl);
      this.emptyVao = gl.createVertexArray();
    }
    this.packed = "u_origin" in this.programs.spheres.uniforms;
    this.motion = null;
  }

  /** Upload a decoded motion (replacing the previous one). */
  setMotion(m) {
    const gl = this.gl;
    this.release();
    const jointInst = new ArrayBuffer(m.joints * 24), ji = new DataView(jointInst);  // i4 point, 4f colour, f radius
    for (let j = 0; j < m.joints; j++) {
      ji.setInt32(24 * j, j, true);
      for (let k = 0; k < 4; k++) ji.setFloat32(24 * j + 4 + 4 * k, m.jointColors[4 * j + k] / 255, true);
      ji.setFloat32(24 * j + 20, m.jointRadius, true);
    }
    const boneInst = new ArrayBuffer(m.bones * 28), bi = new DataView(boneInst);  // 2i ends, 4f colour, f radius
    for (let b = 0; b < m.bones; b++) {
      bi.setInt32(28 * b, m.boneEnds[2 * b], true);
      bi.setInt32(28 * b + 4, m.boneEnds[2 * b + 1], true);
      for (let k = 0; k < 4; k++) bi.setFloat32(28 * b + 8 + 4 * k, m.boneColors[4 * b + k] / 255, true);
      bi.setFloat32(28 * b + 24, m.boneRadius, true);
    }
    const jointBuf = buffer(gl, gl.ARRAY_BUFFER, jointInst), boneBuf = buffer(gl, gl.ARRAY_BUFFER, boneInst);
    const vaoSpheres = gl.createVertexArray();
    gl.bindVertexArray(vaoSpheres);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.sphere.pos);
    gl.enableVertexAttribArray(0); gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, jointBuf);
    gl.enableVertexAttribArray(1); gl.vertexAttribIPointer(1, 1, gl.INT, 24, 0); gl.vertexAttribDivisor(1, 1);
    gl.enableVertexAttribArray(2); gl.vertexAttribPointer(2, 4, gl.FLOAT, false, 24, 4); gl.vertexAttribDivisor(2, 1);
    gl.enableVertexAttribArray(3); gl.vertexAttribPointer(3, 1, gl.FLOAT, false, 24, 20); gl.vertexAttribDivisor(3, 1);
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, this.sphere.ibo);
    const vaoSegments = gl.createVertexArray();
    gl.bindVertexArray(vaoSegments);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.capsule.off);
    gl.enableVertexAttribArray(0); gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.capsule.t);
    gl.enableVertexAttribArray(1); gl.vertexAttribPointer(1, 1, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, boneBuf);
    gl.enableVertexAttribArray(2); gl.vertexAttribIPointer(2, 2, gl.INT, 28, 0); gl.vertexAttribDivisor(2, 1);
    gl.enableVertexAttribArray(3); gl.vertexAttribPointer(3, 4, gl.FLOAT, false, 28, 8); gl.vertexAttribDivisor(3, 1);
    gl.enableVertexAttribArray(4); gl.vertexAttribPointer(4, 1, gl.FLOAT, false, 28, 24); gl.vertexAttribDivisor(4, 1);
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, this.capsule.ibo);
    gl.bindVertexArray(null);
    const data = dataTexture(gl, m.texels, m.frames, m.joints, this.packed);
    this.motion = { m, tex: data.tex, origin: data.origin, jointBuf, boneBuf, vaoSpheres, vaoSegments };
  }

  release() {
    if (!this.motion) return;
    const gl = this.gl, o = this.motion;
    gl.deleteTexture(o.tex); gl.deleteBuffer(o.jointBuf); gl.deleteBuffer(o.boneBuf);
    gl.deleteVertexArray(o.vaoSpheres); gl.deleteVertexArray(o.vaoSegments);
    this.motion = null;
  }

  /** Resize the drawing buffer to the element's size (device pixels). */
  fit() {
    const dpr = Math.min(window.devicePixelRatio || 1, 2);
    const w = Math.max(1, Math.round(this.canvas.clientWidth * dpr)), h = Math.max(1, Math.round(this.canvas.clientHeight * dpr));
    if (this.canvas.width !== w || this.canvas.height !== h) { this.canvas.width = w; this.canvas.height = h; }
    return [w, h];
  }

  _drawSkeleton(shadow, state, frame) {
    const gl = this.gl, o = this.motion, m = o.m;
    const f = Math.min(Math.max(frame, 0), m.frames - 1);
    for (const [kind, vao, count, inst] of [["spheres", o.vaoSpheres, this.sphere.count, m.joints],
      ["segments", o.vaoSegments, this.capsule.count, m.bones]]) {
      if (!inst) continue;
      const prog = this.programs[shadow ? kind + "_shadow" : kind];
      gl.useProgram(prog.program);
      this._setView(prog, state);
      gl.activeTexture(gl.TEXTURE0 + DATA_UNIT);
      gl.bindTexture(gl.TEXTURE_2D, o.tex);
      setUniform(gl, prog, "u_points", DATA_UNIT);
      setUniform(gl, prog, "u_origin", o.origin(f));
      setUniform(gl, prog, "u_frame", f);
      setUniform(gl, prog, "u_points_per_frame", m.joints);
      setUniform(gl, prog, "u_radius_scale", 1.0);
      setUniform(gl, prog, "u_ramp_length", 0.0);
      gl.bindVertexArray(vao);
      gl.drawElementsInstanced(gl.TRIANGLES, count, gl.UNSIGNED_INT, 0, inst);
    }
    gl.bindVertexArray(null);
  }

  _setView(prog, state) {  // viewer/drawables.py set_view
    const gl = this.gl;
    setUniform(gl, prog, "u_view_proj", state.viewProj);
    setUniform(gl, prog, "u_eye", state.eye);
    setUniform(gl, prog, "u_view_rot", state.viewRot);
    setUniform(gl, prog, "u_key_dir", state.keyDir);
    setUniform(gl, prog, "u_ground_height", this.motion ? this.motion.m.ground : 0);
    setUniform(gl, prog, "u_falloff", 0.45);
  }

  /** Draw frame ``frame`` (clamped to the motion's length). */
  draw(frame) {
    const gl = this.gl;
    const [w, h] = this.fit();
    const cam = this.camera;
    const view = cam.viewMatrix();
    const viewRot = new Float32Array([view[0], view[1], view[2], view[4], view[5], view[6], view[8], view[9], view[10]]);
    const [r, u, b] = cam.axes(), kv = KEY_LIGHT_VIEW;  // view -> world: R^T v
    const keyDir = norm([0, 1, 2].map((i) => kv[0] * r[i] + kv[1] * u[i] + kv[2] * b[i]));
    const state = { viewProj: mul(cam.projectionMatrix(w / h), view), eye: cam.eye, viewRot, keyDir };
    const m = this.motion && this.motion.m;
    let shadowProj = null;
    if (m) {  // viewer/renderer.py _shadow_pass: casters from straight above, MAX blending
      const f = Math.min(Math.max(frame, 0), m.frames - 1);
      const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
      for (let j = 0; j < m.joints; j++) {
        const i = 4 * (f * m.joints + j);
        if (!m.texels[i + 3]) continue;
        for (let k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], m.texels[i + k]); hi[k] = Math.max(hi[k], m.texels[i + k]); }
      }
      if (lo[0] <= hi[0]) {
        const cx = (lo[0] + hi[0]) / 2, cz = (lo[2] + hi[2]) / 2;
        const half = Math.max(1.6, 0.5 * Math.max(hi[0] - lo[0], hi[2] - lo[2]) + 0.6);
        // rows (x -> clip x, z -> clip y, clip z = 0, w = 1), column-major
        shadowProj = new Float32Array([1 / half, 0, 0, 0, 0, 0, 0, 0, 0, 1 / half, 0, 0, -cx / half, -cz / half, 0, 1]);
        gl.bindFramebuffer(gl.FRAMEBUFFER, this.shadow.sharp.fbo);
        gl.viewport(0, 0, SHADOW_SIZE, SHADOW_SIZE);
        gl.clearColor(0, 0, 0, 0);
        gl.clear(gl.COLOR_BUFFER_BIT);
        gl.disable(gl.DEPTH_TEST);
        gl.enable(gl.BLEND);
        gl.blendFunc(gl.ONE, gl.ONE);
        gl.blendEquation(gl.MAX);
        this._drawSkeleton(true, { viewProj: shadowProj, eye: state.eye, viewRot, keyDir }, frame);
        gl.blendEquation(gl.FUNC_ADD);
        gl.disable(gl.BLEND);
        if (this.programs.blur) {  // sharp -> temp -> soft, as viewer/renderer.py
          const blur = this.programs.blur, step = 2.5 / SHADOW_SIZE;
          gl.useProgram(blur.program);
          gl.bindVertexArray(this.emptyVao);
          for (const [src, dst, dir] of [["sharp", "temp", [step, 0]], ["temp", "soft", [0, step]]]) {
            gl.bindFramebuffer(gl.FRAMEBUFFER, this.shadow[dst].fbo);
            gl.activeTexture(gl.TEXTURE0 + SHADOW_UNIT);
            gl.bindTexture(gl.TEXTURE_2D, this.shadow[src].tex);
            setUniform(gl, blur, "u_source", SHADOW_UNIT);
            setUniform(gl, blur, "u_step", dir);
            gl.drawArrays(gl.TRIANGLES, 0, 3);
          }
          gl.bindVertexArray(null);
        }
        gl.bindFramebuffer(gl.FRAMEBUFFER, null);
      }
    }
    gl.viewport(0, 0, w, h);
    gl.clearColor(BACKGROUND[0], BACKGROUND[1], BACKGROUND[2], 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    gl.disable(gl.CULL_FACE);
    const g = this.programs.ground;  // viewer/renderer.py _draw_ground
    gl.useProgram(g.program);
    this._setView(g, state);
    setUniform(gl, g, "u_center", [cam.target[0], cam.target[2]]);
    const fadeRadius = Math.max(6, 2.5 * cam.distance);
    setUniform(gl, g, "u_extent", this.programs.blur ? fadeRadius : Math.max(12, 6 * cam.distance));
    setUniform(gl, g, "u_height", m ? m.ground : 0);
    setUniform(gl, g, "u_base", [0.86, 0.865, 0.875]);
    setUniform(gl, g, "u_line", [0.60, 0.62, 0.66]);
    setUniform(gl, g, "u_background", BACKGROUND);
    setUniform(gl, g, "u_cell", 0.25);
    setUniform(gl, g, "u_fade_center", [cam.target[0], cam.target[2]]);
    setUniform(gl, g, "u_fade_radius", fadeRadius);
    gl.activeTexture(gl.TEXTURE0 + SHADOW_UNIT);
    gl.bindTexture(gl.TEXTURE_2D, this.shadow.sharp.tex);
    setUniform(gl, g, "u_shadow", SHADOW_UNIT);
    gl.activeTexture(gl.TEXTURE0 + SHADOW_SOFT_UNIT);
    gl.bindTexture(gl.TEXTURE_2D, (this.shadow.soft || this.shadow.sharp).tex);
    setUniform(gl, g, "u_shadow_soft", SHADOW_SOFT_UNIT);
    if (shadowProj) {
      setUniform(gl, g, "u_shadow_proj", shadowProj);
      setUniform(gl, g, "u_shadow_strength", 0.6);
    } else setUniform(gl, g, "u_shadow_strength", 0.0);
    gl.bindVertexArray(this.groundVao);
    gl.drawArrays(gl.TRIANGLE_STRIP, 0, 4);
    gl.bindVertexArray(null);
    if (m) {
      gl.enable(gl.BLEND);
      gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
      this._drawSkeleton(false, state, frame);
      gl.disable(gl.BLEND);
    }
  }
}
