// WebGL2 drawing for the rating page: the desktop renderer (viewer/renderer.py with
// viewer/draw_mesh.py, viewer/drawables.py and viewer/ground.py) over the same shaders, which
// the server translates to GLSL ES 3.00 (viewer/web/glsl_es.py) and sends as /api/shaders
// with the renderer's constants ("look").
//
// One WebGL context for the whole page (a Stage): every program is compiled once, and each
// motion is drawn into its own viewport of the one canvas, which lies over the views' boxes
// and shows through where nothing is drawn. A motion is uploaded once: its joints of every
// frame to a data texture (shaders/frame_data.glsl), and for a skinned body its joints'
// skinning transforms to another; the body's mesh and skin weights are uploaded once per
// page. Changing frame is a uniform.

import { mul, norm } from "./camera.js";
import { shapedVertices, vertexNormals } from "./codec.js";

const DATA_TEXTURE_WIDTH = 4096;  // viewer/gpu_data.py
const DATA_UNIT = 0;              // viewer/drawables.py

// ------------------------------------------------------------------ GL plumbing
function compile(gl, type, source, name) {
  const s = gl.createShader(type);
  gl.shaderSource(s, source);
  gl.compileShader(s);
  return { shader: s, name };
}

function link(gl, vs, fs) {
  const p = gl.createProgram();
  gl.attachShader(p, vs.shader);
  gl.attachShader(p, fs.shader);
  gl.linkProgram(p);
  return { program: p, vs, fs, uniforms: null };
}

/** Check a linked program (after every program was sent: the driver may compile them in
 * parallel meanwhile) and read its uniforms. */
function finish(gl, prog) {
  if (!gl.getProgramParameter(prog.program, gl.LINK_STATUS)) {
    for (const st of [prog.vs, prog.fs]) {
      if (!gl.getShaderParameter(st.shader, gl.COMPILE_STATUS)) throw new Error(`${st.name}: ${gl.getShaderInfoLog(st.shader)}`);
    }
    throw new Error(`${prog.vs.name} + ${prog.fs.name}: ${gl.getProgramInfoLog(prog.program)}`);
  }
  prog.uniforms = {};
  for (let i = 0, n = gl.getProgramParameter(prog.program, gl.ACTIVE_UNIFORMS); i < n; i++) {
    const info = gl.getActiveUniform(prog.program, i);
    prog.uniforms[info.name] = { loc: gl.getUniformLocation(prog.program, info.name), type: info.type };
  }
  return prog;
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
    case gl.FLOAT_MAT4: gl.uniformMatrix4fv(u.loc, false, value); break;
    default: throw new Error(`uniform ${name}: unsupported type ${u.type}`);
  }
}

/** viewer/gpu_data.py DataTexture: ``frames`` x ``perFrame`` RGBA32F texels (``texels``, 4
 * floats a texel), whole frames side by side in rows; ``origin(f)`` is frame f's first texel. */
function dataTexture(gl, texels, frames, perFrame) {
  const limit = gl.getParameter(gl.MAX_TEXTURE_SIZE);
  const perRow = Math.max(1, Math.floor(Math.min(DATA_TEXTURE_WIDTH, limit) / perFrame));
  const rows = Math.ceil(frames / perRow), width = perFrame * Math.min(perRow, frames);
  const padded = new Float32Array(width * rows * 4);
  for (let f = 0; f < frames; f++) {
    const at = ((f / perRow | 0) * width + (f % perRow) * perFrame) * 4;
    padded.set(texels.subarray(f * perFrame * 4, (f + 1) * perFrame * 4), at);
  }
  const tex = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, tex);
  gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA32F, width, rows, 0, gl.RGBA, gl.FLOAT, padded);
  for (const p of [gl.TEXTURE_MIN_FILTER, gl.TEXTURE_MAG_FILTER]) gl.texParameteri(gl.TEXTURE_2D, p, gl.NEAREST);
  for (const p of [gl.TEXTURE_WRAP_S, gl.TEXTURE_WRAP_T]) gl.texParameteri(gl.TEXTURE_2D, p, gl.CLAMP_TO_EDGE);
  const origin = (f) => { const c = Math.min(Math.max(f, 0), frames - 1); return [(c % perRow) * perFrame, c / perRow | 0]; };
  return { tex, origin };
}

function buffer(gl, target, data) {
  const b = gl.createBuffer();
  gl.bindBuffer(target, b);
  gl.bufferData(target, data, gl.STATIC_DRAW);
  return b;
}

/** A vertex array: ``attrs`` = [location, buffer, size, type, stride, offset, {int, divisor, normalized}]. */
function vertexArray(gl, attrs, ibo = null) {
  const vao = gl.createVertexArray();
  gl.bindVertexArray(vao);
  for (const [loc, buf, size, type, stride, offset, opt = {}] of attrs) {
    gl.bindBuffer(gl.ARRAY_BUFFER, buf);
    gl.enableVertexAttribArray(loc);
    if (opt.int) gl.vertexAttribIPointer(loc, size, type, stride, offset);
    else gl.vertexAttribPointer(loc, size, type, Boolean(opt.normalized), stride, offset);
    if (opt.divisor) gl.vertexAttribDivisor(loc, opt.divisor);
  }
  if (ibo) gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ibo);
  gl.bindVertexArray(null);
  return vao;
}

/** Instances of spheres (one point each) or capsules (two): the buffer of
 * viewer/drawables.py sphere_set / segment_set (point(s) int, RGBA, radius). */
function instances(gl, points, colors, radii) {
  const ends = points[0].length, stride = 4 * ends + 20;
  const data = new ArrayBuffer(points.length * stride), v = new DataView(data);
  points.forEach((p, i) => {
    p.forEach((e, k) => v.setInt32(i * stride + 4 * k, e, true));
    for (let k = 0; k < 4; k++) v.setFloat32(i * stride + 4 * ends + 4 * k, colors[i][k], true);
    v.setFloat32(i * stride + 4 * ends + 16, radii[i], true);
  });
  return { buf: buffer(gl, gl.ARRAY_BUFFER, data), count: points.length, ends, stride };
}

/** Whether WebGL draws on the CPU here (SwiftShader, llvmpipe: no GPU it may use). */
function softwareRenderer(gl) {
  const info = gl.getExtension("WEBGL_debug_renderer_info");
  const name = String(gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
  return /swiftshader|llvmpipe|softpipe|software/i.test(name);
}

// ------------------------------------------------------------------ the stage
/** The page's one WebGL2 context: programs, unit meshes, the body, and the views' drawing. */
export class Stage {
  constructor(canvas, shaders, primitives) {
    // Multisampled on a GPU. On a software rasterizer multisampling halves the frame rate
    // (SwiftShader: ~6 -> ~12 frames a second for two bodies on the 2-core dev machine), so
    // there the context is made again, on a fresh canvas, without it.
    const attrs = { alpha: true, premultipliedAlpha: true };
    let gl = canvas.getContext("webgl2", { ...attrs, antialias: true });
    if (!gl) throw new Error("this browser has no WebGL2");
    this.software = softwareRenderer(gl);
    if (this.software) {
      const fresh = canvas.cloneNode(false);
      canvas.replaceWith(fresh);
      const lose = gl.getExtension("WEBGL_lose_context");
      if (lose) lose.loseContext();
      canvas = fresh;
      gl = canvas.getContext("webgl2", { ...attrs, antialias: false });
    }
    this.gl = gl;
    this.canvas = canvas;
    this.look = shaders.look;
    const stages = {};
    const stage = (key, type) => stages[key] || (stages[key] = compile(gl, type, shaders.sources[key], key));
    const linked = {};
    for (const [name, p] of Object.entries(shaders.programs)) {
      linked[name] = link(gl, stage(p.vertex, gl.VERTEX_SHADER), stage(p.fragment, gl.FRAGMENT_SHADER));
    }
    this.programs = {};
    for (const [name, prog] of Object.entries(linked)) this.programs[name] = finish(gl, prog);
    const sp = primitives.sphere, cp = primitives.capsule, qp = primitives.splat;
    this.sphere = { pos: buffer(gl, gl.ARRAY_BUFFER, sp.positions), ibo: buffer(gl, gl.ELEMENT_ARRAY_BUFFER, sp.indices), count: sp.indices.length };
    this.capsule = { off: buffer(gl, gl.ARRAY_BUFFER, cp.offsets), t: buffer(gl, gl.ARRAY_BUFFER, cp.t), ibo: buffer(gl, gl.ELEMENT_ARRAY_BUFFER, cp.indices), count: cp.indices.length };
    this.splat = { corners: buffer(gl, gl.ARRAY_BUFFER, qp.corners), ibo: buffer(gl, gl.ELEMENT_ARRAY_BUFFER, qp.indices), count: qp.indices.length };
    const quad = buffer(gl, gl.ARRAY_BUFFER, new Float32Array([-1, -1, 1, -1, -1, 1, 1, 1]));
    this.groundVao = vertexArray(gl, [[0, quad, 2, gl.FLOAT, 0, 0]]);
    this.body = null;
    this.shapes = new Map();  // betas -> the shaped rest mesh's positions and normals
  }

  /** Upload the body model (decodeBody) once: faces, skin joints and weights. */
  setBody(body, id) {
    const gl = this.gl;
    this.body = {
      id, data: body, faces: buffer(gl, gl.ELEMENT_ARRAY_BUFFER, body.faces),
      indexType: body.faces instanceof Uint32Array ? gl.UNSIGNED_INT : gl.UNSIGNED_SHORT, count: body.faces.length,
      joints: buffer(gl, gl.ARRAY_BUFFER, body.skinJoints), weights: buffer(gl, gl.ARRAY_BUFFER, body.skinWeights),
    };
    this.shapes.clear();
  }

  /** The rest mesh of a shape (viewer/body.py body_mesh_node: shaped vertices and their normals), made once a shape. */
  shape(betas) {
    const key = Array.from(betas).join(",");
    let s = this.shapes.get(key);
    if (!s) {
      const gl = this.gl, v = shapedVertices(this.body.data, betas);
      s = { pos: buffer(gl, gl.ARRAY_BUFFER, v), normal: buffer(gl, gl.ARRAY_BUFFER, vertexNormals(v, this.body.data.faces)) };
      this.shapes.set(key, s);
      if (this.shapes.size > 8) {
        const [oldKey, old] = this.shapes.entries().next().value;
        gl.deleteBuffer(old.pos); gl.deleteBuffer(old.normal);
        this.shapes.delete(oldKey);
      }
    }
    return s;
  }

  /** A decoded motion, uploaded; ``color`` is its body's RGB (the rating screen's colour for its side). */
  motion(m, color) { return new MotionDrawable(this, m, color); }

  /** Fit the drawing buffer to the canvas's size on the page (device pixels); returns the scale. */
  fit() {
    const dpr = Math.min(window.devicePixelRatio || 1, 2);
    const w = Math.max(1, Math.round(this.canvas.clientWidth * dpr)), h = Math.max(1, Math.round(this.canvas.clientHeight * dpr));
    if (this.canvas.width !== w || this.canvas.height !== h) { this.canvas.width = w; this.canvas.height = h; }
    return dpr;
  }

  /** Draw every view: [{rect: [x, y, w, h] CSS pixels from the canvas's top-left, camera,
   * motion (a MotionDrawable or null), frame, skeleton (bool: the x-ray skeleton)}].
   * ``ground: false`` draws the bodies alone (their silhouettes, for the browser test). */
  draw(views, { ground = true } = {}) {
    this.withGround = ground;
    const gl = this.gl, dpr = this.fit();
    gl.disable(gl.SCISSOR_TEST);
    gl.viewport(0, 0, this.canvas.width, this.canvas.height);
    gl.clearColor(0, 0, 0, 0);  // transparent between the views: the page shows through
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.SCISSOR_TEST);
    for (const v of views) {
      const x = Math.round(v.rect[0] * dpr), w = Math.round((v.rect[0] + v.rect[2]) * dpr) - x;
      const top = Math.round(v.rect[1] * dpr), h = Math.round((v.rect[1] + v.rect[3]) * dpr) - top;
      if (w > 0 && h > 0) this._drawView(v, [x, this.canvas.height - top - h, w, h]);
    }
    gl.disable(gl.SCISSOR_TEST);
  }

  _drawView(v, [x, y, w, h]) {  // viewer/renderer.py Renderer.render, as the rating screen fills its scene
    const gl = this.gl, look = this.look, cam = v.camera, m = v.motion;
    gl.viewport(x, y, w, h);
    gl.scissor(x, y, w, h);
    const view = cam.viewMatrix();
    const [r, u, b] = cam.axes(), kv = look.key_light_view;  // view -> world: R^T v
    const state = {
      viewProj: mul(cam.projectionMatrix(w / h), view), eye: cam.eye,
      keyDir: norm([0, 1, 2].map((i) => kv[0] * r[i] + kv[1] * u[i] + kv[2] * b[i])), ground: m ? m.m.ground : 0,
    };
    const bg = look.background;
    gl.clearColor(bg[0], bg[1], bg[2], 0);  // alpha 0: the contact shadow is gathered there
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    gl.disable(gl.CULL_FACE);
    gl.disable(gl.BLEND);
    const mesh = m && m.mesh, skeleton = m && (!mesh || v.skeleton);
    if (mesh && !skeleton) m.drawMesh(state, v.frame, 1.0);  // opaque first: the ground behind it is not shaded
    if (m && this.withGround) {  // the contact shadow, into alpha (Renderer._shadow_pass)
      gl.colorMask(false, false, false, true);
      gl.depthMask(false);
      gl.enable(gl.BLEND);
      gl.blendFunc(gl.ONE, gl.ONE);
      gl.blendEquation(gl.MAX);
      if (mesh) m.drawShadowProxy(state, v.frame);
      if (skeleton) m.drawSkeleton(state, v.frame, true);
      gl.blendEquation(gl.FUNC_ADD);
      gl.colorMask(true, true, true, true);
      gl.depthMask(true);
    }
    if (this.withGround) this._drawGround(state, cam);
    if (m) {
      gl.enable(gl.BLEND);
      gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
      if (skeleton) m.drawSkeleton(state, v.frame, false);
      if (mesh && skeleton) m.drawMesh(state, v.frame, look.xray_alpha);  // see-through: the skeleton shows inside
    }
    gl.disable(gl.BLEND);
    gl.disable(gl.DEPTH_TEST);
    // the page composites this canvas over the page: the view is opaque whatever its alpha held
    gl.colorMask(false, false, false, true);
    gl.clearColor(0, 0, 0, 1);
    gl.clear(gl.COLOR_BUFFER_BIT);
    gl.colorMask(true, true, true, true);
  }

  _drawGround(state, cam) {  // viewer/ground.py Ground.draw, blended as Renderer._draw_ground
    const gl = this.gl, g = this.programs.ground, look = this.look.ground;
    gl.enable(gl.BLEND);
    gl.blendFuncSeparate(gl.ONE_MINUS_DST_ALPHA, gl.ZERO, gl.ONE, gl.ZERO);  // colour x (1 - shadow), alpha 1
    gl.useProgram(g.program);
    this.setView(g, state);
    const fade = Math.max(look.fade_min_radius, look.fade_per_distance * cam.distance);
    setUniform(gl, g, "u_center", [cam.target[0], cam.target[2]]);
    setUniform(gl, g, "u_extent", fade);
    setUniform(gl, g, "u_height", state.ground);
    setUniform(gl, g, "u_base", look.base);
    setUniform(gl, g, "u_line", look.line);
    setUniform(gl, g, "u_background", this.look.background);
    setUniform(gl, g, "u_cell", look.cell);
    setUniform(gl, g, "u_fade_center", [cam.target[0], cam.target[2]]);
    setUniform(gl, g, "u_fade_radius", fade);
    gl.bindVertexArray(this.groundVao);
    gl.drawArrays(gl.TRIANGLE_STRIP, 0, 4);
    gl.bindVertexArray(null);
    gl.disable(gl.BLEND);
  }

  setView(prog, state) {  // viewer/drawables.py set_view
    const gl = this.gl, shadow = this.look.shadow;
    setUniform(gl, prog, "u_view_proj", state.viewProj);
    setUniform(gl, prog, "u_eye", state.eye);
    setUniform(gl, prog, "u_key_dir", state.keyDir);
    setUniform(gl, prog, "u_ground_height", state.ground);
    setUniform(gl, prog, "u_falloff", shadow.falloff);
    setUniform(gl, prog, "u_shadow_strength", shadow.strength);
  }
}

// ------------------------------------------------------------------ a motion on the GPU
/** One motion uploaded: its points (and skinning transforms), skeleton instances, and for a
 * body the mesh's vertex array and shadow proxy (viewer/draw_mesh.py MeshDrawable). */
class MotionDrawable {
  constructor(stage, m, color) {
    const gl = stage.gl;
    this.stage = stage;
    this.m = m;
    this.color = color;
    this.objects = { textures: [], buffers: [], vaos: [] };
    this.points = this._texture(m.points, m.frames, m.joints);
    const K = m.skeletonJoints, col = (arr, i) => [0, 1, 2, 3].map((k) => arr[4 * i + k] / 255);
    const joints = Array.from({ length: K }, (_, j) => [j]);
    const bones = Array.from({ length: m.bones }, (_, i) => [m.boneEnds[2 * i], m.boneEnds[2 * i + 1]]);
    this.spheres = this._instances(joints, joints.map((_, j) => col(m.jointColors, j)), joints.map(() => m.jointRadius));
    this.segments = this._instances(bones, bones.map((_, i) => col(m.boneColors, i)), bones.map(() => m.boneRadius));
    this.mesh = null;
    if (m.skin) {
      const body = stage.body;
      if (!body || body.id !== m.bodyId) throw new Error("the motion's body is not loaded");
      this.transforms = this._texture(m.skin.transforms, m.frames, 3 * m.joints);
      const shape = stage.shape(m.skin.betas);
      this.mesh = vertexArray(gl, [[0, shape.pos, 3, gl.FLOAT, 0, 0], [1, shape.normal, 3, gl.FLOAT, 0, 0],
        [2, body.joints, 4, gl.BYTE, 0, 0, { int: true }], [3, body.weights, 4, gl.UNSIGNED_SHORT, 0, 0, { normalized: true }]], body.faces);
      this.objects.vaos.push(this.mesh);
      const proxy = stage.look.shadow_proxy, white = [1, 1, 1, 1];
      this.proxyBones = this._instances(proxy.bones.map((b) => [b[0], b[1]]), proxy.bones.map(() => white), proxy.bones.map((b) => b[2]));
      this.proxyHead = this._instances([[proxy.head[0]]], [white], [proxy.head[1]]);
    }
  }

  _texture(texels, frames, perFrame) {
    const t = dataTexture(this.stage.gl, texels, frames, perFrame);
    this.objects.textures.push(t.tex);
    return t;
  }

  /** Instances with their lit and their shadow-splat vertex arrays (viewer/drawables.py _Instanced). */
  _instances(points, colors, radii) {
    if (!points.length) return null;
    const gl = this.stage.gl, st = this.stage, inst = instances(gl, points, colors, radii);
    const one = inst.ends === 1, s = inst.stride, endsType = [1, inst.ends, gl.INT, s, 0, { int: true, divisor: 1 }];
    const color = [4, gl.FLOAT, s, 4 * inst.ends, { divisor: 1 }], radius = [1, gl.FLOAT, s, 4 * inst.ends + 16, { divisor: 1 }];
    const lit = one
      ? vertexArray(gl, [[0, st.sphere.pos, 3, gl.FLOAT, 0, 0], [1, inst.buf, ...endsType.slice(1)], [2, inst.buf, ...color], [3, inst.buf, ...radius]], st.sphere.ibo)
      : vertexArray(gl, [[0, st.capsule.off, 3, gl.FLOAT, 0, 0], [1, st.capsule.t, 1, gl.FLOAT, 0, 0], [2, inst.buf, ...endsType.slice(1)],
        [3, inst.buf, ...color], [4, inst.buf, ...radius]], st.capsule.ibo);
    const splat = vertexArray(gl, [[0, st.splat.corners, 2, gl.FLOAT, 0, 0], [1, inst.buf, ...endsType.slice(1)], [2, inst.buf, ...radius]], st.splat.ibo);
    this.objects.buffers.push(inst.buf);
    this.objects.vaos.push(lit, splat);
    return { lit, splat, count: inst.count, spheres: one };
  }

  _drawInstances(set, state, frame, shadow, texture) {
    if (!set) return;
    const gl = this.stage.gl, st = this.stage;
    const prog = st.programs[shadow ? (set.spheres ? "splat_spheres" : "splat_segments") : (set.spheres ? "spheres" : "segments")];
    gl.useProgram(prog.program);
    st.setView(prog, state);
    gl.activeTexture(gl.TEXTURE0 + DATA_UNIT);
    gl.bindTexture(gl.TEXTURE_2D, texture.tex);
    setUniform(gl, prog, "u_points", DATA_UNIT);
    setUniform(gl, prog, "u_origin", texture.origin(frame));
    setUniform(gl, prog, "u_radius_scale", shadow ? st.look.shadow.radius_scale : 1.0);
    setUniform(gl, prog, "u_ramp_length", 0.0);
    gl.bindVertexArray(shadow ? set.splat : set.lit);
    const count = shadow ? st.splat.count : set.spheres ? st.sphere.count : st.capsule.count;
    gl.drawElementsInstanced(gl.TRIANGLES, count, gl.UNSIGNED_INT, 0, set.count);
    gl.bindVertexArray(null);
  }

  drawSkeleton(state, frame, shadow) {
    this._drawInstances(this.spheres, state, frame, shadow, this.points);
    this._drawInstances(this.segments, state, frame, shadow, this.points);
  }

  drawShadowProxy(state, frame) {
    this._drawInstances(this.proxyBones, state, frame, true, this.points);
    this._drawInstances(this.proxyHead, state, frame, true, this.points);
  }

  drawMesh(state, frame, alpha) {  // viewer/draw_mesh.py MeshDrawable.draw
    const gl = this.stage.gl, st = this.stage, prog = st.programs.mesh, body = st.body;
    gl.useProgram(prog.program);
    st.setView(prog, state);
    gl.activeTexture(gl.TEXTURE0 + DATA_UNIT);
    gl.bindTexture(gl.TEXTURE_2D, this.transforms.tex);
    setUniform(gl, prog, "u_transforms", DATA_UNIT);
    setUniform(gl, prog, "u_origin", this.transforms.origin(frame));
    setUniform(gl, prog, "u_color", [...this.color, alpha]);
    gl.frontFace(body.data.clockwise ? gl.CW : gl.CCW);
    gl.cullFace(gl.BACK);
    gl.enable(gl.CULL_FACE);
    gl.bindVertexArray(this.mesh);
    gl.drawElements(gl.TRIANGLES, body.count, body.indexType, 0);
    gl.bindVertexArray(null);
    gl.disable(gl.CULL_FACE);
  }

  /** World position of the root (column 0) at ``frame``, or null when missing. */
  root(frame) {
    const m = this.m, f = Math.min(Math.max(frame, 0), m.frames - 1), i = 4 * f * m.joints;
    return m.points[i + 3] ? [m.points[i], m.points[i + 1], m.points[i + 2]] : null;
  }

  release() {
    const gl = this.stage.gl, o = this.objects;
    o.textures.forEach((t) => gl.deleteTexture(t));
    o.buffers.forEach((b) => gl.deleteBuffer(b));
    o.vaos.forEach((v) => gl.deleteVertexArray(v));
    this.objects = { textures: [], buffers: [], vaos: [] };
  }
}
