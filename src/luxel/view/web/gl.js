// gl.js — the WebGL2 renderer: instanced sphere impostors, PLT atlases, a shadow map.
//
// Per-particle data are instanced vertex attributes (no texture-size limit on N); the
// textures live in one 2-D texture array of padded tiles, laid out `tiles.x` x `tiles.y`
// per layer, within MAX_TEXTURE_SIZE and MAX_ARRAY_TEXTURE_LAYERS (checked in layout()).
import { add, cross, dot, len, lookAt, mul, norm, ortho, scale, sub } from './camera.js';

const LOC = { corner: 0, center: 1, radius: 2, value: 3, tile: 4, coef: 5 };
export const BLACK = 0xFFFFFFFF;
const MODES = { 'plt': 0, 'phong': 1, 'phong-shadows': 2 };
const SOFTWARE = /swiftshader|llvmpipe|softpipe|software|basic render|mesa offscreen/i;

async function shaderSource(url, cache) {
  if (!cache.has(url)) cache.set(url, fetch(url).then((r) => {
    if (!r.ok) throw new Error(`${url}: HTTP ${r.status}`);
    return r.text();
  }));
  let src = await cache.get(url);
  const m = src.match(/^\/\/#include (\S+)$/m);
  if (m) src = src.replace(m[0], await shaderSource(new URL(m[1], url).href, cache));
  return src;
}

export class GLRenderer {
  constructor(canvas) {
    this.canvas = canvas;
    // No MSAA: one ray per pixel centre, as the CPU renderer (images compare pixel for pixel).
    const gl = canvas.getContext('webgl2', { antialias: false, alpha: false, depth: true,
      preserveDrawingBuffer: true, powerPreference: 'high-performance' });
    if (!gl) throw new Error('WebGL2 is not available');
    this.gl = gl;
    const ext = gl.getExtension('WEBGL_debug_renderer_info');
    this.rendererName = ext ? gl.getParameter(ext.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
    this.software = SOFTWARE.test(this.rendererName);
    this.maxTexture = gl.getParameter(gl.MAX_TEXTURE_SIZE);
    this.maxLayers = gl.getParameter(gl.MAX_ARRAY_TEXTURE_LAYERS);
    this.n = 0;
    this.tex = null;
    // A software rasteriser pays per shadow-map texel every frame (2048^2: ~0.25 s with
    // llvmpipe on 2 cores); a quarter of the texels keeps Phong + shadows interactive there.
    this.shadowSize = Math.min(this.software ? 1024 : 2048, this.maxTexture);
  }

  async init(base) {
    const gl = this.gl, cache = new Map();
    const get = (f) => shaderSource(new URL(`shaders/${f}`, base).href, cache);
    const [vs, fs, ds] = await Promise.all([get('sphere.vert'), get('sphere.frag'), get('depth.frag')]);
    this.prog = this.program(vs, fs);
    this.depthProg = this.program(vs, ds);
    this.vao = gl.createVertexArray();
    gl.bindVertexArray(this.vao);
    const quad = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, quad);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array([-1, -1, 1, -1, -1, 1, 1, 1]), gl.STATIC_DRAW);
    gl.enableVertexAttribArray(LOC.corner);
    gl.vertexAttribPointer(LOC.corner, 2, gl.FLOAT, false, 0, 0);
    this.buf = {};
    for (const k of ['center', 'radius', 'value', 'tile', 'coef']) this.buf[k] = gl.createBuffer();
    this.setValues(null);
    this.clearTextures();
    // 1x1 stand-ins so every sampler has a valid texture of its type.
    this.palette = this.rgbTexture(new Float32Array([0.5, 0.5, 0.5]));
    this.lut = this.rgbTexture(new Float32Array([0.5, 0.5, 0.5]));
    this.emptyAtlas = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, this.emptyAtlas);
    gl.texStorage3D(gl.TEXTURE_2D_ARRAY, 1, gl.R8, 1, 1, 1);
    gl.activeTexture(gl.TEXTURE3);
    this.shadowTex = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, this.shadowTex);
    gl.texStorage2D(gl.TEXTURE_2D, 1, gl.DEPTH_COMPONENT32F, this.shadowSize, this.shadowSize);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_COMPARE_MODE, gl.COMPARE_REF_TO_TEXTURE);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_COMPARE_FUNC, gl.LEQUAL);
    this.shadowFbo = gl.createFramebuffer();
    gl.bindFramebuffer(gl.FRAMEBUFFER, this.shadowFbo);
    gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.DEPTH_ATTACHMENT, gl.TEXTURE_2D, this.shadowTex, 0);
    gl.drawBuffers([gl.NONE]);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.bindTexture(gl.TEXTURE_2D, null);
    gl.activeTexture(gl.TEXTURE0);
  }

  program(vsrc, fsrc) {
    const gl = this.gl;
    const compile = (type, src) => {
      const s = gl.createShader(type);
      gl.shaderSource(s, src); gl.compileShader(s);
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
      return s;
    };
    const p = gl.createProgram();
    gl.attachShader(p, compile(gl.VERTEX_SHADER, vsrc));
    gl.attachShader(p, compile(gl.FRAGMENT_SHADER, fsrc));
    gl.bindAttribLocation(p, LOC.corner, 'a_corner');
    gl.bindAttribLocation(p, LOC.center, 'a_center');
    gl.bindAttribLocation(p, LOC.radius, 'a_radius');
    gl.bindAttribLocation(p, LOC.value, 'a_value');
    gl.bindAttribLocation(p, LOC.tile, 'a_tile');
    for (let j = 0; j < 4; j++) gl.bindAttribLocation(p, LOC.coef + j, `a_coef${j}`);
    gl.linkProgram(p);
    if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
    const u = {};
    const n = gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS);
    for (let i = 0; i < n; i++) {
      const name = gl.getActiveUniform(p, i).name.replace(/\[0\]$/, '');
      u[name] = gl.getUniformLocation(p, name);
    }
    return { p, u };
  }

  rgbTexture(data) {
    const gl = this.gl, t = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, t);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGB32F, data.length / 3, 1, 0, gl.RGB, gl.FLOAT, data);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    return t;
  }

  setPalette(colors) { this.gl.deleteTexture(this.palette); this.palette = this.rgbTexture(colors); }
  setLut(colors) { this.gl.deleteTexture(this.lut); this.lut = this.rgbTexture(colors); }

  instanced(loc, buffer, data, size, type, integer = false, stride = 0, offset = 0, normalized = false) {
    const gl = this.gl;
    gl.bindVertexArray(this.vao);
    gl.bindBuffer(gl.ARRAY_BUFFER, buffer);
    if (data !== undefined) gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
    gl.enableVertexAttribArray(loc);
    if (integer) gl.vertexAttribIPointer(loc, size, type, stride, offset);
    else gl.vertexAttribPointer(loc, size, type, normalized, stride, offset);
    gl.vertexAttribDivisor(loc, 1);
  }

  // positions (N, 3) Float32Array, radii (N,) Float32Array.
  setGeometry(positions, radii) {
    const gl = this.gl;
    this.n = radii.length;
    this.instanced(LOC.center, this.buf.center, positions, 3, gl.FLOAT);
    this.instanced(LOC.radius, this.buf.radius, radii, 1, gl.FLOAT);
  }

  // Per-particle colour values (Float32Array (N,)), or null for none.
  setValues(values) {
    const gl = this.gl;
    gl.bindVertexArray(this.vao);
    if (values) this.instanced(LOC.value, this.buf.value, values, 1, gl.FLOAT);
    else { gl.disableVertexAttribArray(LOC.value); gl.vertexAttrib1f(LOC.value, 0); }
  }

  clearTextures() {
    const gl = this.gl;
    gl.bindVertexArray(this.vao);
    gl.disableVertexAttribArray(LOC.tile);
    gl.vertexAttribI4ui(LOC.tile, BLACK, 0, 0, 0);
    for (let j = 0; j < 4; j++) { gl.disableVertexAttribArray(LOC.coef + j); gl.vertexAttrib4f(LOC.coef + j, 0, 0, 0, 0); }
    if (this.tex && this.tex.atlas) gl.deleteTexture(this.tex.atlas);
    this.tex = null;
  }

  // The atlas layout for `tiles` tiles of res x res texels: tiles per layer and layers.
  layout(tiles, res) {
    const p = res + 2;
    for (const edge of [Math.min(4096, this.maxTexture), this.maxTexture]) {
      const tx = Math.floor(edge / p);
      const ty = Math.max(1, Math.min(tx, Math.ceil(tiles / tx)));
      const layers = Math.max(1, Math.ceil(tiles / (tx * ty)));
      if (layers <= this.maxLayers) return { tx, ty, layers, width: tx * p, height: ty * p };
    }
    throw new Error(`${tiles} textures of ${res}x${res} exceed this GPU's texture limits ` +
      `(${this.maxTexture} texels, ${this.maxLayers} layers)`);
  }

  // Start a texture set: meta from /tex/<rep>/meta, tile (N,) Uint32Array, coef or null.
  beginTextures(meta, tile, coef) {
    const gl = this.gl;
    this.clearTextures();
    const lay = this.layout(meta.tiles, meta.res);
    const atlas = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, atlas);
    const u8 = meta.format === 'u8';
    gl.texStorage3D(gl.TEXTURE_2D_ARRAY, 1, u8 ? gl.R8 : gl.R16F, lay.width, lay.height, lay.layers);
    gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    this.instanced(LOC.tile, this.buf.tile, tile, 1, gl.UNSIGNED_INT, true);
    if (coef) {
      const stride = meta.stride * (meta.coef_format === 'u8' ? 1 : 2);
      const type = meta.coef_format === 'u8' ? gl.UNSIGNED_BYTE : gl.HALF_FLOAT;
      gl.bindBuffer(gl.ARRAY_BUFFER, this.buf.coef);
      gl.bufferData(gl.ARRAY_BUFFER, coef, gl.STATIC_DRAW);
      for (let j = 0; j < meta.stride / 4; j++) {
        this.instanced(LOC.coef + j, this.buf.coef, undefined, 4, type, false, stride,
          j * 4 * (meta.coef_format === 'u8' ? 1 : 2), meta.coef_format === 'u8');
      }
    }
    this.tex = { meta, lay, atlas, loaded: 0, ready: false };
    return lay;
  }

  // A new tile index (N,) Uint32Array for the current set: a bake in progress finished chunks.
  updateTiles(tile) {
    this.instanced(LOC.tile, this.buf.tile, tile, 1, this.gl.UNSIGNED_INT, true);
  }

  // Layer `index` of the atlas: rows x width texels (Uint8Array or Uint16Array of halfs).
  uploadLayer(index, data, rows) {
    const gl = this.gl, t = this.tex;
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, t.atlas);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    const u8 = t.meta.format === 'u8';
    gl.texSubImage3D(gl.TEXTURE_2D_ARRAY, 0, 0, 0, index, t.lay.width, rows, 1, gl.RED,
      u8 ? gl.UNSIGNED_BYTE : gl.HALF_FLOAT, data);
    // max: a bake in progress uploads layers out of order (the skipped ones hold only
    // PENDING tiles, which never read the atlas).
    t.loaded = Math.max(t.loaded, Math.min(t.meta.tiles, (index + 1) * t.lay.tx * t.lay.ty));
    // PCA needs the mean and every basis tile before any particle can be drawn with it.
    t.ready = t.meta.kind !== 'pca' || t.loaded >= t.meta.tiles;
  }

  // Fit the light's orthographic camera to the bounding sphere; world light direction l.
  lightMatrix(l, centre, radius) {
    const fwd = scale(l, -1);
    let right = cross(fwd, [0, 0, 1]);
    if (len(right) < 1e-6) right = cross(fwd, [0, 1, 0]);
    right = norm(right);
    const up = cross(right, fwd);
    const eye = add(centre, scale(l, 2 * radius));
    return mul(ortho(radius, radius, radius * 0.9, radius * 3.1), lookAt(eye, fwd, right, up));
  }

  // s: { camera, mode, color: {mode, rgb, range}, background, light (world), bounds: {centre, radius} }
  draw(s) {
    const gl = this.gl, W = this.canvas.width, H = this.canvas.height;
    const { centre, radius } = s.bounds;
    const d = len(sub(s.camera.eye, centre));
    const near = Math.max(d - radius * 1.01, d * 1e-4, 1e-6), far = d + radius * 1.01;
    const m = s.camera.matrices(W / H, near, far);
    // plt with a bake in progress: particles not baked yet are lit with Phong + shadows.
    const shadows = s.mode === 'phong-shadows' || (s.mode === 'plt' && !!s.pendingShadows);
    let lightVP = null;
    gl.bindVertexArray(this.vao);
    // Fixed texture units (0 atlas, 1 palette, 2 colormap, 3 shadow map), bound before any
    // pass so that no sampler ever sees the shadow map while it is being rendered into.
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, this.tex ? this.tex.atlas : this.emptyAtlas);
    gl.activeTexture(gl.TEXTURE1); gl.bindTexture(gl.TEXTURE_2D, this.palette);
    gl.activeTexture(gl.TEXTURE2); gl.bindTexture(gl.TEXTURE_2D, this.lut);
    gl.activeTexture(gl.TEXTURE3); gl.bindTexture(gl.TEXTURE_2D, null);
    const colorUniforms = (u) => {
      const c = s.color;
      gl.uniform1i(u.u_palette, 1);
      gl.uniform1i(u.u_lut, 2);
      gl.uniform1i(u.u_colorMode, c.mode);
      gl.uniform3fv(u.u_color, c.rgb);
      gl.uniform2fv(u.u_range, c.range || [0, 1]);
    };
    gl.enable(gl.DEPTH_TEST);
    gl.depthFunc(gl.LESS);
    if (shadows && this.n > 0) {
      lightVP = this.lightMatrix(s.light, centre, radius);
      gl.bindFramebuffer(gl.FRAMEBUFFER, this.shadowFbo);
      gl.viewport(0, 0, this.shadowSize, this.shadowSize);
      gl.clear(gl.DEPTH_BUFFER_BIT);
      const { p, u } = this.depthProg;
      gl.useProgram(p);
      gl.uniformMatrix4fv(u.u_viewProj, false, lightVP);
      gl.uniform1i(u.u_ortho, 1);
      gl.uniform3fv(u.u_dir, scale(s.light, -1));
      gl.uniform3fv(u.u_eye, [0, 0, 0]);
      gl.uniform3fv(u.u_camUp, [0, 0, 1]);
      colorUniforms(u);
      gl.drawArraysInstanced(gl.TRIANGLE_STRIP, 0, 4, this.n);
      gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    }
    gl.viewport(0, 0, W, H);
    const bg = s.background;
    const enc = (c) => (c <= 0.0031308 ? c * 12.92 : 1.055 * Math.pow(c, 1 / 2.4) - 0.055);
    gl.clearColor(enc(bg[0]), enc(bg[1]), enc(bg[2]), 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    if (this.n === 0) return;
    const { p, u } = this.prog;
    gl.useProgram(p);
    gl.uniformMatrix4fv(u.u_viewProj, false, m.viewProj);
    gl.uniform1i(u.u_ortho, 0);
    gl.uniform3fv(u.u_eye, s.camera.eye);
    gl.uniform3fv(u.u_dir, m.fwd);
    gl.uniform3fv(u.u_camUp, m.up);
    gl.uniform1i(u.u_mode, MODES[s.mode]);
    gl.uniform3fv(u.u_background, bg);
    colorUniforms(u);
    gl.activeTexture(gl.TEXTURE3); gl.bindTexture(gl.TEXTURE_2D, this.shadowTex);
    gl.uniform1i(u.u_shadow, 3);
    gl.uniformMatrix4fv(u.u_lightViewProj, false, lightVP || new Float32Array(16));
    gl.uniform1f(u.u_shadowTexel, 2 * radius / this.shadowSize);
    gl.uniform3fv(u.u_light, s.light);
    gl.uniform4fv(u.u_phong, s.phong);
    const t = this.tex;
    gl.uniform1i(u.u_atlas, 0);
    gl.uniform1i(u.u_texReady, t && t.ready && t.loaded > 0 ? 1 : 0);
    gl.uniform1i(u.u_pendingShadows, s.pendingShadows ? 1 : 0);
    if (t) {
      const mt = t.meta;
      gl.uniform2ui(u.u_tiles, t.lay.tx, t.lay.ty);
      gl.uniform1i(u.u_res, mt.res);
      gl.uniform1i(u.u_param, mt.parametrization === 'equal-area' ? 1 : 0);
      gl.uniform1f(u.u_scale, mt.format === 'u8' ? mt.scale * 255 : mt.scale);
      gl.uniform1ui(u.u_tilesLoaded, t.loaded);
      gl.uniform1i(u.u_pca, mt.kind === 'pca' ? 1 : 0);
      gl.uniform1i(u.u_k, mt.k || 0);
      gl.uniform1i(u.u_coefU8, mt.coef_format === 'u8' ? 1 : 0);
      const lo = new Float32Array(16), hi = new Float32Array(16);
      if (mt.lo) { lo.set(mt.lo); hi.set(mt.hi); }
      gl.uniform4fv(u.u_lo, lo); gl.uniform4fv(u.u_hi, hi);
    } else {
      gl.uniform2ui(u.u_tiles, 1, 1);
      gl.uniform1i(u.u_pca, 0);
    }
    gl.drawArraysInstanced(gl.TRIANGLE_STRIP, 0, 4, this.n);
  }
}
