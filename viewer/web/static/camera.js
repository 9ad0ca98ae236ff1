// The desktop's orbit camera (viewer/camera.py) for the page: the same projection, orbit and
// follow mode, in column-major matrices for WebGL. Framing is not done here: the server frames
// every view with the desktop's one framing function (camera.frame_camera) and the page takes
// its cameras (/api/trials/{id}/cameras).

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
  constructor() {
    this.target = [0, 0.9, 0]; this.yaw = 35; this.pitch = 15; this.distance = 4; this.fovY = 40;
    this.follow = false; this.followHeight = 0.9; this.followOffset = [0, 0];
  }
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
  /** Take a camera the server framed (viewer/camera.py frame_camera(...).to_dict()). */
  assign(c) {
    this.target = [...c.target]; this.yaw = c.yaw; this.pitch = c.pitch; this.distance = c.distance; this.fovY = c.fov_y;
    this.follow = c.follow; this.followHeight = c.follow_height; this.followOffset = [...c.follow_offset];
  }
  /** viewer/camera.py Camera.update: in follow mode, keep the target over the root (x, z). */
  update(root) {
    if (this.follow && root && root.every(Number.isFinite)) {
      this.target = [root[0] + this.followOffset[0], this.followHeight, root[2] + this.followOffset[1]];
    }
  }
}


export { mul, norm };
