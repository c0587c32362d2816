// camera.js — the viewer's pinhole camera, with luxel.Camera's conventions (DESIGN.md):
// world right-handed, z up; eye looks at target; up fixes the roll; fov_y in degrees;
// pixel (0, 0) top-left. Orbit, pan and zoom act on eye/target; the state round-trips
// through the page URL so that a view can be shared.

export const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
export const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
export const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
export const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
export const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
export const len = (a) => Math.sqrt(dot(a, a));
export const norm = (a) => scale(a, 1 / len(a));

// Rodrigues' rotation of v about the unit axis k by angle a (radians).
export function rotate(v, k, a) {
  const c = Math.cos(a), s = Math.sin(a);
  return add(add(scale(v, c), scale(cross(k, v), s)), scale(k, dot(k, v) * (1 - c)));
}

// Column-major 4x4 matrices, as WebGL expects.
export function mul(a, b) {
  const o = new Float32Array(16);
  for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) {
    let s = 0;
    for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
    o[c * 4 + r] = s;
  }
  return o;
}

export function lookAt(eye, fwd, right, up) {
  return new Float32Array([
    right[0], up[0], -fwd[0], 0,
    right[1], up[1], -fwd[1], 0,
    right[2], up[2], -fwd[2], 0,
    -dot(right, eye), -dot(up, eye), dot(fwd, eye), 1]);
}

export function perspective(fovY, aspect, near, far) {
  const f = 1 / Math.tan(fovY * Math.PI / 360);
  return new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0,
    0, 0, (far + near) / (near - far), -1, 0, 0, 2 * far * near / (near - far), 0]);
}

export function ortho(hw, hh, near, far) {
  return new Float32Array([1 / hw, 0, 0, 0, 0, 1 / hh, 0, 0,
    0, 0, -2 / (far - near), 0, 0, 0, -(far + near) / (far - near), 1]);
}

export class Camera {
  constructor(eye, target, up = [0, 0, 1], fov = 30) {
    this.eye = eye.slice(); this.target = target.slice(); this.up = up.slice(); this.fov = fov;
  }

  clone() { return new Camera(this.eye, this.target, this.up, this.fov); }

  // luxel.Camera.basis(): forward, right, up (orthonormal).
  basis() {
    const fwd = norm(sub(this.target, this.eye));
    let right = cross(fwd, this.up);
    if (len(right) < 1e-9) right = cross(fwd, Math.abs(fwd[2]) > 0.9 ? [0, 1, 0] : [0, 0, 1]);
    right = norm(right);
    return [fwd, right, cross(right, fwd)];
  }

  // luxel.Camera.fit: look along `dir` at the bounding sphere (centre, radius) of the scene.
  static fit(centre, radius, aspect, dir = [-1, 1.3, -0.9], fov = 30, margin = 1.05) {
    const d = norm(dir);
    const hy = fov * Math.PI / 360, hx = Math.atan(Math.tan(hy) * aspect);
    const dist = radius * margin / Math.sin(Math.min(hx, hy));
    return new Camera(sub(centre, scale(d, dist)), centre, [0, 0, 1], fov);
  }

  // Drag by (dx, dy) radians: about the world up through the target, then about the
  // camera's right axis, never past the poles (the view would flip).
  orbit(dx, dy) {
    const k = norm(this.up);
    let off = rotate(sub(this.eye, this.target), k, -dx);
    const [, right] = this.basis();
    const tilted = rotate(off, right, -dy);
    const ang = Math.acos(Math.max(-1, Math.min(1, dot(norm(tilted), k))));
    if (ang > 0.01 && ang < Math.PI - 0.01) off = tilted;
    this.eye = add(this.target, off);
  }

  // Move eye and target in the image plane by (dx, dy) pixels of an image `h` pixels high.
  pan(dx, dy, h) {
    const [, right, up] = this.basis();
    const d = len(sub(this.eye, this.target));
    const s = 2 * d * Math.tan(this.fov * Math.PI / 360) / h;
    const m = add(scale(right, -dx * s), scale(up, dy * s));
    this.eye = add(this.eye, m); this.target = add(this.target, m);
  }

  // Scale the eye's distance to the target by `f` (> 1 moves away).
  zoom(f) {
    this.eye = add(this.target, scale(sub(this.eye, this.target), f));
  }

  matrices(aspect, near, far) {
    const [fwd, right, up] = this.basis();
    const view = lookAt(this.eye, fwd, right, up);
    const proj = perspective(this.fov, aspect, near, far);
    return { view, proj, viewProj: mul(proj, view), fwd, right, up };
  }

  toParams(p) {
    const f = (v) => v.map((x) => +x.toPrecision(7)).join(',');
    p.set('eye', f(this.eye)); p.set('target', f(this.target)); p.set('up', f(this.up));
    p.set('fov', String(+this.fov.toPrecision(6)));
  }

  static fromParams(p) {
    const v = (k) => {
      const s = p.get(k); if (!s) return null;
      const a = s.split(',').map(Number);
      return a.length === 3 && a.every(Number.isFinite) ? a : null;
    };
    const eye = v('eye'), target = v('target');
    if (!eye || !target) return null;
    const fov = Number(p.get('fov') || 30);
    const c = new Camera(eye, target, v('up') || [0, 0, 1], fov > 0 && fov < 180 ? fov : 30);
    return len(sub(eye, target)) > 0 ? c : null;
  }
}
