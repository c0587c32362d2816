// viewer.js — the luxel viewer page: state, data loading, controls, and the two back ends
// (WebGL2 in the browser, gl.js; frames from the server's CPU renderer, remote.js).
//
// Data arrive progressively: a frame's positions and radii first (drawn at once, Phong-lit
// as a stand-in), then its textures, one atlas layer at a time. The state (camera, lighting,
// representation, frame, colours, back end) lives in the URL's hash, so a view can be shared.
// window.luxel exposes the viewer to tests and benchmarks (see docs/view.md).
//
// While the server warms up (compiles or loads its kernels) and while a bake runs in the
// background (`luxel view FILE`), /api/status is polled: the page says what it waits for,
// and the finished chunks' textures replace the Phong + shadows stand-in as they arrive.
import { Camera, add, cross, len, norm, scale, sub } from './camera.js';
import { GLRenderer } from './gl.js';
import { PENDING, describeBake, doneChunks, newLayers, waitText } from './bake.js';
import { RemoteRenderer } from './remote.js';

const $ = (id) => document.getElementById(id);
const BASE = new URL('./', import.meta.url);
const ROOT = new URL('../', BASE);
const api = (p) => new URL(`api/${p}`, ROOT).href;
const PHONG = [0.25, 0.75, 0.25, 40];         // luxel.render.Phong defaults
const LIGHT = [-0.1, 0.5, 0.85];              // camera space: right, up, towards the viewer
const BACKGROUND = [1, 1, 1];                 // linear white, as luxel.render
const MODES = ['plt', 'phong', 'phong-shadows'];

const params = new URLSearchParams(location.search);
for (const [k, v] of new URLSearchParams(location.hash.slice(1))) params.set(k, v);

const S = {                                   // the viewer's state
  info: null, mode: 'plt', rep: 'raw', frame: 0, colorBy: 'auto', cmap: 'viridis',
  render: 'client', camera: null, playing: false, size: null,
};
let gl = null, remote = null, glError = null;
let warm = { ready: false }, bake = null;     // the server's /api/status (see pollStatus)
let autoMode = false;                         // the lighting was not chosen: follow the bake
let firstFrame = null;                        // epoch ms of the first frame shown (benchmarks)
let firstServerFrame = null;                  // ... and of the first frame from the server
let firstRequest = null;                      // ... and of the first request for one
let notice = '';   // a lasting message (why this back end), shown when no progress is
const status = (msg, error = false) => { $('status').textContent = msg || notice; $('status').className = error ? 'error' : ''; };

async function getJSON(url) {
  const r = await fetch(url);
  if (!r.ok) throw new Error(`${url}: HTTP ${r.status} ${(await r.text()).slice(0, 200)}`);
  return r.json();
}
async function getBytes(url) {
  const r = await fetch(url);
  if (!r.ok) throw new Error(`${url}: HTTP ${r.status} ${(await r.text()).slice(0, 200)}`);
  return { buf: await r.arrayBuffer(), headers: r.headers };
}

// ---- caches of frame data (fetched ahead while playing) ---------------------------------
class LRU {
  constructor(n) { this.n = n; this.m = new Map(); }
  get(k, make) {
    if (this.m.has(k)) { const v = this.m.get(k); this.m.delete(k); this.m.set(k, v); return v; }
    const v = make(); this.m.set(k, v);
    while (this.m.size > this.n) this.m.delete(this.m.keys().next().value);
    v.catch(() => this.m.delete(k));
    return v;
  }
}
const geometryCache = new LRU(6), valueCache = new LRU(6);

function geometry(k) {
  return geometryCache.get(k, async () => {
    const [p, r] = await Promise.all([getBytes(api(`frame/${k}/positions`)), getBytes(api(`frame/${k}/radii`))]);
    const positions = new Float32Array(p.buf), radii = new Float32Array(r.buf);
    // Bounding sphere of this frame (particles may move between frames).
    const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    let rmax = 0;
    for (let i = 0; i < radii.length; i++) {
      for (let a = 0; a < 3; a++) {
        const x = positions[3 * i + a];
        if (x < lo[a]) lo[a] = x; if (x > hi[a]) hi[a] = x;
      }
      if (radii[i] > rmax) rmax = radii[i];
    }
    const centre = radii.length ? scale(add(lo, hi), 0.5) : [0, 0, 0];
    const radius = radii.length ? len(sub(hi, lo)) / 2 + rmax : 1;
    return { k, positions, radii, bounds: { centre, radius } };
  });
}

function values(k, name) {
  return valueCache.get(`${k}/${name}`, async () => {
    const { buf, headers } = await getBytes(api(`frame/${k}/values/${encodeURIComponent(name)}`));
    const range = (headers.get('X-Luxel-Range') || '0,1').split(',').map(Number);
    return { values: new Float32Array(buf), range };
  });
}

function prefetch(k) {
  for (let j = 1; j <= 2; j++) {
    const f = (k + j) % S.info.n_frames;
    if (f !== k) { geometry(f); const by = colorSpec(); if (by.attr) values(f, by.attr); }
  }
}

// ---- colours -----------------------------------------------------------------------------
function colorSpec() {
  let by = S.colorBy;
  if (by === 'auto') by = S.info.type_names.length > 1 ? 'type' : 'none';
  if (by === 'none') return { mode: 0, by };
  if (by === 'type') return { mode: 1, by, attr: 'type' };
  return { mode: 2, by, attr: by };
}
const luts = new Map();
async function lut(name) {
  if (!luts.has(name)) luts.set(name, getBytes(api(`colormap/${encodeURIComponent(name)}`)).then((r) => new Float32Array(r.buf)));
  return luts.get(name);
}
const toSrgb = (c) => Math.round(255 * (c <= 0.0031308 ? c * 12.92 : 1.055 * Math.pow(c, 1 / 2.4) - 0.055));
const css = (rgb) => `rgb(${rgb.map((c) => toSrgb(Math.min(1, Math.max(0, c)))).join(',')})`;

async function legend(spec, range) {
  const el = $('legend');
  el.textContent = '';
  if (spec.mode === 1) {
    S.info.type_names.forEach((name, i) => {
      const sw = document.createElement('span'); sw.className = 'sw';
      sw.style.background = css(S.info.type_colors[i]);
      el.append(sw, name);
    });
  } else if (spec.mode === 2) {
    const table = await lut(S.cmap), n = table.length / 3;
    const c = document.createElement('canvas'); c.width = 128; c.height = 12;
    const ctx = c.getContext('2d');
    for (let x = 0; x < 128; x++) {
      const i = Math.min(n - 1, Math.floor((x + 0.5) / 128 * n));
      ctx.fillStyle = css([table[3 * i], table[3 * i + 1], table[3 * i + 2]]);
      ctx.fillRect(x, 0, 1, 12);
    }
    el.append(`${spec.attr} ${(+range[0]).toPrecision(3)}`, c, `${(+range[1]).toPrecision(3)}`);
  }
}

// ---- drawing -----------------------------------------------------------------------------
let current = { geometry: null, color: { mode: 0, rgb: [0.5, 0.5, 0.5], range: [0, 1] } };
const fpsTimes = [];
let drawScheduled = false, drawn = 0;

function worldLight(cam) {
  const [fwd, right, up] = cam.basis();
  return norm(add(add(scale(right, LIGHT[0]), scale(up, LIGHT[1])), scale(fwd, -LIGHT[2])));
}

// While the server compiles its kernels (a first start: seconds), a browser with WebGL
// draws the picture itself, so the canvas is never blank; the server's frames replace it
// when they come. Not on a warm start (the server is ready in ~2 s), and in a software
// rasteriser only for small sets: there a picture of 0.5M particles costs ~10 s of CPU
// (llvmpipe, 2 cores, measured), taken from the server compiling on the same machine, which
// it would delay by seconds; the wait notice says what the server is doing instead.
const PREVIEW_SOFTWARE_MAX = 50000;
const previewing = () => S.render === 'server' && !warm.first && !!gl && warm.seconds > 2.5
  && (!gl.software || S.info.frames[S.frame].n <= PREVIEW_SOFTWARE_MAX);

function drawNow() {
  // The server draws from its own copy of the data: its first frame need not wait for the
  // page to fetch the positions.
  if (S.render === 'server' && !previewing()) { requestRemote(); return; }
  if (!current.geometry) return;
  if (S.render === 'server') { $('gl').hidden = false; $('remote').hidden = true; requestRemote(); }
  const mode = S.render === 'server' && S.mode === 'plt' ? 'phong-shadows' : S.mode;
  gl.draw({ camera: S.camera, mode, color: current.color, background: BACKGROUND,
    light: worldLight(S.camera), phong: PHONG, bounds: current.geometry.bounds,
    pendingShadows: baking(S.frame) });
  tick();
}

function tick() {
  drawn++;
  if (firstFrame === null) firstFrame = performance.timeOrigin + performance.now();
  const t = performance.now();
  fpsTimes.push(t);
  while (fpsTimes.length && fpsTimes[0] < t - 1000) fpsTimes.shift();
  $('fps').textContent = `${fpsTimes.length} fps`;
}

// The readout says "idle" once nothing has been drawn for a second (frames are drawn on demand).
setInterval(() => {
  const t = performance.now();
  while (fpsTimes.length && fpsTimes[0] < t - 1000) fpsTimes.shift();
  if (!fpsTimes.length) $('fps').textContent = 'idle';
}, 500);

function requestDraw() {
  if (drawScheduled) return;
  drawScheduled = true;
  requestAnimationFrame(() => { drawScheduled = false; drawNow(); saveHash(); });
}

// Server frames are at most REMOTE_EDGE pixels on the long side (the page stretches them):
// a full-screen 4K canvas would cost the CPU renderer 8x a 1024x1024 frame.
const REMOTE_EDGE = 2048;
function remoteView() {
  const c = S.camera, spec = colorSpec();
  const canvas = $('gl');
  const f = Math.min(1, REMOTE_EDGE / Math.max(canvas.width, canvas.height));
  // plt on a frame the bake has not started: all of it is the Phong + shadows stand-in.
  const mode = S.mode === 'plt' && !S.info.frames[S.frame].reps.includes(S.rep) ? 'phong-shadows' : S.mode;
  return { frame: S.frame, mode, rep: S.rep, eye: c.eye, target: c.target, up: c.up,
    fov: c.fov, width: Math.max(16, Math.round(canvas.width * f)),
    height: Math.max(16, Math.round(canvas.height * f)),
    color_by: spec.by, cmap: S.cmap, format: params.get('format') || 'jpeg' };
}
function requestRemote() {
  if (firstRequest === null) firstRequest = performance.timeOrigin + performance.now();
  remote.request(remoteView());
}

// ---- loading a frame / textures ----------------------------------------------------------
let generation = 0;

async function loadColors(k) {
  const spec = colorSpec();
  const color = { mode: spec.mode, rgb: S.info.default_color, range: [0, 1] };
  $('cmapLabel').hidden = spec.mode !== 2;
  if (spec.mode === 0) { if (gl) gl.setValues(null); legend(spec); return color; }
  const v = await values(k, spec.attr);
  color.range = v.range;
  if (gl) {
    gl.setValues(v.values);
    if (spec.mode === 1) gl.setPalette(new Float32Array(S.info.type_colors.flat()));
    else gl.setLut(await lut(S.cmap));
  }
  legend(spec, v.range);
  return color;
}

async function loadTextures(k, rep, gen) {
  if (!gl || S.render !== 'client') return;
  gl.clearTextures();
  live = null;
  if (S.mode !== 'plt' || !S.info.frames[k].reps.includes(rep)) return;
  const base = `frame/${k}/tex/${encodeURIComponent(rep)}`;
  const meta = await getJSON(api(`${base}/meta`));
  const [tile, coef] = await Promise.all([
    getBytes(api(`${base}/tile`)).then((r) => new Uint32Array(r.buf)),
    meta.kind === 'pca' ? getBytes(api(`${base}/coef`)).then((r) => r.buf) : null]);
  if (gen !== generation) return;
  const lay = gl.beginTextures(meta, tile, coef && (meta.coef_format === 'u8' ? new Uint8Array(coef) : new Uint16Array(coef)));
  live = meta.partial ? { k, rep, base, lay, meta, done: doneChunks(tile, meta), busy: false } : null;
  const per = lay.tx * lay.ty;
  for (let L = 0; L < lay.layers; L++) {
    // A bake in progress: layers holding no finished chunk yet are fetched when they have one.
    if (live && !tile.subarray(L * per, (L + 1) * per).some((t) => t !== PENDING)) continue;
    status(`textures ${rep}: layer ${L + 1} of ${lay.layers}`);
    const { buf, headers } = await getBytes(api(`${base}/layer/${L}?tx=${lay.tx}&ty=${lay.ty}`));
    if (gen !== generation) return;
    const rows = Number(headers.get('X-Luxel-Shape').split(',')[0]);
    gl.uploadLayer(L, meta.format === 'u8' ? new Uint8Array(buf) : new Uint16Array(buf), rows);
    // Show progress after layers 1, 2, 4, 8, ... and the last: a redraw per layer would cost
    // as much as the uploads themselves for a million particles on a slow GPU.
    if (((L + 1) & L) === 0 || L === lay.layers - 1) requestDraw();
  }
  status('');
}

// ---- a bake in progress ------------------------------------------------------------------
let live = null;   // the partial texture set on the GPU: {k, rep, base, lay, meta, done}

function baking(k) {
  const f = bake && bake.frames[k];
  return !!f && !f.complete;
}

// More chunks are done: fetch the atlas layers holding them, then the new tile index (so
// no particle points at a tile that has not arrived), and draw.
async function refreshLive(gen) {
  const L0 = live;
  if (!L0 || L0.busy || S.render !== 'client' || !gl) return;
  L0.busy = true;
  try {
    const meta = await getJSON(api(`${L0.base}/meta`));
    if (!meta.partial) { if (gen === generation) await apply(); return; }   // finished: the final set
    const tile = new Uint32Array((await getBytes(api(`${L0.base}/tile`))).buf);
    if (gen !== generation || live !== L0) return;
    const { done, layers } = newLayers(tile, meta, L0.done, L0.lay.tx * L0.lay.ty);
    for (const L of layers) {
      const { buf, headers } = await getBytes(api(`${L0.base}/layer/${L}?tx=${L0.lay.tx}&ty=${L0.lay.ty}`));
      if (gen !== generation || live !== L0) return;
      const rows = Number(headers.get('X-Luxel-Shape').split(',')[0]);
      gl.uploadLayer(L, meta.format === 'u8' ? new Uint8Array(buf) : new Uint16Array(buf), rows);
    }
    gl.updateTiles(tile);
    L0.done = done;
    L0.meta = meta;
    requestDraw();
  } finally { L0.busy = false; }
}

function showWait() {
  const el = $('wait');
  // Hidden once the server draws (the first mode's kernels are in; others may still compile).
  el.hidden = warm.first || S.render !== 'server' || firstServerFrame !== null;
  if (!el.hidden) el.textContent = waitText(warm);
}

// Poll the server's warm-up and bake; react to what changed.
let polling = false, previewed = false;
async function pollStatus() {
  if (polling) return;
  polling = true;
  try {
    // The view goes along: the background bake does the particles visible in it first.
    const c = S.camera, cv = $('gl');
    const view = c ? `&view=${[...c.eye, ...c.target, ...c.up, c.fov, cv.width / cv.height].map((x) => +x.toPrecision(7)).join(',')}` : '';
    const st = await getJSON(api(`status?frame=${S.frame}${view}`));
    const wasReady = warm.ready, wasFirst = warm.first;
    warm = st.warmup;
    const before = bake && bake.frames[S.frame];
    bake = st.bake;
    showWait();
    $('bake').textContent = describeBake(bake, S.frame, warm.ready);
    if (!wasReady && warm.ready && warm.error) status(`server warm-up failed: ${warm.error}`, true);
    if (bake) {
      let infoChanged = false;
      bake.frames.forEach((f, k) => {
        const reps = S.info.frames[k].reps;
        if (f.n_chunks !== null && !reps.length) { S.info.frames[k].reps = ['raw']; infoChanged = true; }
      });
      const f = bake.frames[S.frame];
      if (before && f.complete && !before.complete) {
        await refreshInfo();   // the final representations
        return;
      }
      if (infoChanged && menusChanged()) return;
      const changed = !before || before.chunks_done !== f.chunks_done || before.complete !== f.complete
        || before.preview_chunks_done !== f.preview_chunks_done;
      if (changed && S.mode === 'plt') {
        if (S.render === 'server') requestDraw();
        else if (live && live.k === S.frame) refreshLive(generation);
        else if (!live && f.n_chunks !== null && S.info.frames[S.frame].reps.includes(S.rep)) apply();
      }
    }
    if (!wasFirst && warm.first && S.render === 'server') requestDraw();
    // New representations (e.g. `luxel compress` after the bake, as the demo does): the
    // menus list them without a reload.
    if (st.reps && JSON.stringify(st.reps) !== JSON.stringify(S.info.frames[S.frame].reps)) await refreshInfo();
    if (previewing() && !previewed) { previewed = true; requestDraw(); }
  } catch (e) { /* the server may be gone: the WebSocket says so */ }
  finally {
    polling = false;
    const busy = !warm.ready || (bake && bake.running);
    setTimeout(pollStatus, busy ? 700 : 5000);
  }
}

// The menus again after S.info changed (the selection kept); redraws in plt mode. True when
// it redrew.
function menusChanged() {
  const mode = S.mode, rep = S.rep;
  fillMenus(); S.mode = mode; $('mode').value = mode;
  if (S.info.frames[S.frame].reps.includes(rep)) $('rep').value = rep;
  $('colorBy').value = S.colorBy; $('cmap').value = S.cmap;
  $('mode').options[0].disabled = !S.info.frames[S.frame].reps.length;
  if (autoMode && S.info.frames[S.frame].reps.length && S.mode !== 'plt') { S.mode = 'plt'; $('mode').value = 'plt'; }
  if (S.mode === 'plt') { apply(); return true; }
  return false;
}
async function refreshInfo() {
  S.info = await getJSON(api('info'));
  menusChanged();
}

// Apply S: fetch what the current frame/colours/textures need, then draw. Resolves when
// everything has been drawn once (tests and benchmarks wait on it).
async function apply({ textures = true } = {}) {
  const gen = ++generation;
  const k = S.frame;
  $('frame').value = k;
  $('frameLabel').textContent = `${k + 1} / ${S.info.n_frames}`;
  $('count').textContent = `${S.info.frames[k].n.toLocaleString()} particles`;
  try {
    // The server draws from its own copy of the data: asked at once, and once.
    const serverOnly = S.render === 'server' && !previewing();
    if (serverOnly) drawNow();
    const g = await geometry(k);
    if (gen !== generation) return;
    if (gl && current.geometry !== g) gl.setGeometry(g.positions, g.radii);
    current.geometry = g;
    current.color = await loadColors(k);
    if (gen !== generation) return;
    if (!serverOnly) drawNow();
    if (S.info.n_frames > 1) prefetch(k);
    if (textures) await loadTextures(k, S.rep, gen);
    if (gen !== generation) return;
    if (!serverOnly) drawNow();
    saveHash();
  } catch (e) {
    status(String(e.message || e), true);
    throw e;
  }
}

// ---- URL state ---------------------------------------------------------------------------
let hashTimer = null;
function saveHash() {
  clearTimeout(hashTimer);
  hashTimer = setTimeout(() => {
    const p = new URLSearchParams();
    S.camera.toParams(p);
    p.set('mode', S.mode); p.set('rep', S.rep); p.set('frame', S.frame);
    p.set('color', S.colorBy); p.set('cmap', S.cmap); p.set('render', S.render);
    if (S.size) p.set('size', S.size.join('x'));
    history.replaceState(null, '', `#${p}`);
  }, 150);
}

// ---- controls ----------------------------------------------------------------------------
function fitCamera() {
  const c = $('gl');
  return Camera.fit(S.info.centre, S.info.radius, c.width / c.height);
}

function resize() {
  const view = $('view');
  const dpr = window.devicePixelRatio || 1;
  let w, h;
  if (S.size) { [w, h] = S.size; view.classList.add('fixed'); view.style.width = `${w}px`; view.style.height = `${h}px`; }
  else { w = Math.max(16, Math.round(view.clientWidth * dpr)); h = Math.max(16, Math.round(view.clientHeight * dpr)); }
  for (const c of [$('gl'), $('remote')]) {
    c.width = w; c.height = h;
    c.style.width = S.size ? `${w}px` : '100%'; c.style.height = S.size ? `${h}px` : '100%';
  }
  requestDraw();
}

function setRender(which) {
  if (which === 'client' && !gl) { status(`WebGL2 unavailable: ${glError}; using the server`, true); which = 'server'; }
  S.render = which;
  $('render').value = which;
  $('gl').hidden = which !== 'client';
  $('remote').hidden = which !== 'server';
  if (which === 'server' && !remote) {
    const u = new URL('ws/render', ROOT); u.protocol = location.protocol === 'https:' ? 'wss:' : 'ws:';
    remote = new RemoteRenderer($('remote'), u.href);
    remote.onframe = (h) => {
      if (firstServerFrame === null) firstServerFrame = performance.timeOrigin + performance.now();
      if (S.render === 'server') { $('gl').hidden = true; $('remote').hidden = false; }
      tick(); $('backend').textContent = `server: render ${h.render_ms} ms, encode ${h.encode_ms} ms`; };
    remote.onerror = (e) => status(e, true);
    remote.onclose = () => status('the server-side renderer disconnected (is luxel view still running?)', true);
  }
  if (which === 'client') $('backend').textContent = `WebGL2: ${gl.rendererName}${gl.software ? ' (software)' : ''}`;
  // Textures are loaded for the WebGL back end only; switching to it loads them.
  if (which === 'client' && S.info && current.geometry && !(gl.tex && gl.tex.ready)) apply();
  else requestDraw();
}

function cycle(list, v) { return list[(list.indexOf(v) + 1) % list.length]; }

function bindControls() {
  const el = $('view');
  const pointers = new Map();
  let last = null;
  const h = () => $('gl').clientHeight || $('gl').height;
  el.addEventListener('contextmenu', (e) => e.preventDefault());
  el.addEventListener('pointerdown', (e) => {
    try { el.setPointerCapture(e.pointerId); } catch (err) { /* synthetic or finished pointer */ }
    pointers.set(e.pointerId, { x: e.clientX, y: e.clientY, button: e.button, shift: e.shiftKey });
    last = null;
  });
  const end = (e) => { pointers.delete(e.pointerId); last = null; };
  el.addEventListener('pointerup', end);
  el.addEventListener('pointercancel', end);
  el.addEventListener('pointermove', (e) => {
    const p = pointers.get(e.pointerId);
    if (!p) return;
    const dx = e.clientX - p.x, dy = e.clientY - p.y;
    if (pointers.size === 1) {
      if (p.button === 2 || p.button === 1 || p.shift) S.camera.pan(dx, dy, h());
      else S.camera.orbit(dx * 0.008, dy * 0.008);
    } else if (pointers.size === 2) {
      // Two fingers: the midpoint pans, the change of spread zooms.
      const [a, b] = [...pointers.values()];
      const spread = Math.hypot(a.x - b.x, a.y - b.y);
      p.x = e.clientX; p.y = e.clientY;
      const spread2 = Math.hypot(a.x - b.x, a.y - b.y);
      if (last !== null && spread2 > 0) S.camera.zoom(spread / spread2);
      last = spread2;
      S.camera.pan(dx / 2, dy / 2, h());
      requestDraw();
      return;
    }
    p.x = e.clientX; p.y = e.clientY;
    requestDraw();
  });
  el.addEventListener('wheel', (e) => {
    e.preventDefault();
    S.camera.zoom(Math.exp(Math.sign(e.deltaY) * Math.min(Math.abs(e.deltaY), 200) * 0.0015));
    requestDraw();
  }, { passive: false });
  $('reset').onclick = () => { S.camera = fitCamera(); requestDraw(); };
  $('mode').onchange = (e) => { S.mode = e.target.value; autoMode = false; apply(); };
  $('rep').onchange = (e) => { S.rep = e.target.value; apply(); };
  $('colorBy').onchange = (e) => { S.colorBy = e.target.value; apply({ textures: false }); };
  $('cmap').onchange = (e) => { S.cmap = e.target.value; apply({ textures: false }); };
  $('render').onchange = (e) => setRender(e.target.value);
  $('frame').oninput = (e) => { S.frame = Number(e.target.value); apply(); };
  $('play').onclick = () => togglePlay();
  $('shot').onclick = () => screenshot();
  $('helpBtn').onclick = () => { $('help').hidden = !$('help').hidden; };
  window.addEventListener('resize', () => { if (!S.size) resize(); });
  window.addEventListener('keydown', (e) => {
    if (e.target.tagName === 'SELECT' || e.target.tagName === 'INPUT' && e.target.type !== 'range') return;
    const k = e.key;
    const orbit = (x, y) => { S.camera.orbit(x, y); requestDraw(); };
    if (k === 'r' || k === 'R') { S.camera = fitCamera(); requestDraw(); }
    else if (k >= '1' && k <= '3') { S.mode = MODES[Number(k) - 1]; autoMode = false; $('mode').value = S.mode; apply(); }
    else if (k === 't' || k === 'T') { const reps = S.info.frames[S.frame].reps; if (reps.length) { S.rep = cycle(reps, S.rep); $('rep').value = S.rep; apply(); } }
    else if (k === 'c' || k === 'C') { S.colorBy = cycle([...$('colorBy').options].map((o) => o.value), S.colorBy); $('colorBy').value = S.colorBy; apply({ textures: false }); }
    else if (k === ' ') { e.preventDefault(); togglePlay(); }
    else if (k === 'ArrowRight' || k === 'ArrowLeft') { e.preventDefault(); step(k === 'ArrowRight' ? 1 : -1); }
    else if (k === 'a' || k === 'A') orbit(-0.05, 0);
    else if (k === 'd' || k === 'D') orbit(0.05, 0);
    else if (k === 'w' || k === 'W') orbit(0, -0.05);
    else if (k === 's' || k === 'S') orbit(0, 0.05);
    else if (k === '+' || k === '=') { S.camera.zoom(0.9); requestDraw(); }
    else if (k === '-' || k === '_') { S.camera.zoom(1 / 0.9); requestDraw(); }
    else if (k === 'g' || k === 'G') setRender(S.render === 'client' ? 'server' : 'client');
    else if (k === 'p' || k === 'P') screenshot();
    else if (k === 'h' || k === 'H' || k === '?') $('help').hidden = !$('help').hidden;
    else if (k === 'Escape') $('help').hidden = true;
  });
}

function step(d) {
  const n = S.info.n_frames;
  S.frame = (S.frame + d + n) % n;
  return apply();
}

let playTimer = null;
function togglePlay() {
  S.playing = !S.playing;
  $('play').innerHTML = S.playing ? '&#10074;&#10074;' : '&#9654;';
  const next = async () => {
    if (!S.playing) return;
    const t = performance.now();
    try { await step(1); } catch (e) { S.playing = false; return; }
    playTimer = setTimeout(next, Math.max(0, 100 - (performance.now() - t)));  // <= 10 frames/s
  };
  if (S.playing) next(); else clearTimeout(playTimer);
}

function snapshotCanvas() { return S.render === 'server' ? $('remote') : $('gl'); }

function screenshot() {
  if (S.render === 'client') drawNow();  // the draw and the read in one task
  snapshotCanvas().toBlob((b) => {
    const a = document.createElement('a');
    a.href = URL.createObjectURL(b);
    a.download = `luxel-${S.info.name.replace(/\W+/g, '_')}-f${S.frame}-${S.mode}.png`;
    a.click();
    setTimeout(() => URL.revokeObjectURL(a.href), 1000);
  }, 'image/png');
}

function fillMenus() {
  const opts = (sel, items) => { sel.textContent = ''; for (const [v, t] of items) sel.add(new Option(t, v)); };
  const reps = S.info.frames[S.frame].reps;
  opts($('rep'), reps.length ? reps.map((r) => [r, r]) : [['raw', 'none baked']]);
  $('rep').disabled = !reps.length;
  if (!reps.length) { $('mode').options[0].disabled = true; }
  opts($('colorBy'), [['auto', 'auto'], ['none', 'one colour'], ['type', 'by type'],
    ...S.info.attributes.map((a) => [a, a])]);
  opts($('cmap'), S.info.colormaps.map((c) => [c, c]));
  $('frame').max = S.info.n_frames - 1;
  $('frameBox').hidden = S.info.n_frames < 2;
  $('title').textContent = `luxel · ${S.info.name}`;
}

// ---- start -------------------------------------------------------------------------------
async function main() {
  S.info = await getJSON(api('info'));
  fillMenus();
  const reps = S.info.frames[0].reps;
  autoMode = !MODES.includes(params.get('mode'));
  S.mode = !autoMode ? params.get('mode') : (reps.length ? 'plt' : 'phong-shadows');
  if (S.mode === 'plt' && !reps.length) S.mode = 'phong-shadows';
  S.rep = reps.includes(params.get('rep')) ? params.get('rep') : (reps[0] || 'raw');
  S.frame = Math.min(Math.max(0, Number(params.get('frame')) || 0), S.info.n_frames - 1);
  S.colorBy = params.get('color') || 'auto';
  if (![...$('colorBy').options].some((o) => o.value === S.colorBy)) S.colorBy = 'auto';
  S.cmap = params.get('cmap') || 'viridis';
  if (!S.info.colormaps.includes(S.cmap)) $('cmap').add(new Option(S.cmap, S.cmap));
  const size = (params.get('size') || '').match(/^(\d+)x(\d+)$/);
  if (size) S.size = [Math.min(4096, Math.max(16, +size[1])), Math.min(4096, Math.max(16, +size[2]))];
  $('mode').value = S.mode; $('rep').value = S.rep; $('colorBy').value = S.colorBy; $('cmap').value = S.cmap;
  const want = params.get('render') || 'auto';
  resize();
  S.camera = Camera.fromParams(params) || fitCamera();
  // Not client-only: the server's first frame is asked for at once, while this page makes
  // its WebGL context (about a second in a software rasteriser, which then picks the
  // server anyway); a hardware WebGL takes over below.
  if (want !== 'client') setRender('server');
  if (want !== 'server') {
    try { gl = new GLRenderer($('gl')); await gl.init(BASE); } catch (e) { gl = null; glError = e.message || String(e); }
  }
  // Auto: a software rasteriser (SwiftShader, llvmpipe) is slower than the server's ray caster.
  let which = want === 'client' || want === 'server' ? want : (gl && !gl.software ? 'client' : 'server');
  bindControls();
  await pollStatus();   // what the server waits for (warm-up) and bakes, before the first draw
  setRender(which);
  if (want === 'auto' && which === 'server' && gl) {
    notice = `software WebGL (${gl.rendererName.slice(0, 40)}): frames are rendered on the server (G switches)`;
    status('');
  }
  await apply();
}

// The test and benchmark hooks.
window.luxel = {
  state: S,
  ready: null,
  // Epoch ms of the first frame shown (null before); the server's last /api/status.
  firstFrame: () => firstFrame,
  firstServerFrame: () => firstServerFrame,
  firstRequest: () => firstRequest,
  status: () => ({ warmup: warm, bake }),
  // Set state fields ({mode, rep, frame, colorBy, cmap, camera: {eye, target, up, fov}, render}),
  // load what they need and draw; resolves once drawn (server mode: once the frame arrived).
  async set(p = {}) {
    if (p.camera) S.camera = new Camera(p.camera.eye, p.camera.target, p.camera.up || [0, 0, 1], p.camera.fov || 30);
    for (const k of ['mode', 'rep', 'frame', 'colorBy', 'cmap']) if (p[k] !== undefined) S[k] = p[k];
    if (p.mode !== undefined) autoMode = false;
    for (const [k, id] of [['mode', 'mode'], ['rep', 'rep'], ['colorBy', 'colorBy'], ['cmap', 'cmap']]) $(id).value = S[k];
    if (p.render) setRender(p.render);
    if (S.render === 'server') {
      const before = remote.frames;
      await apply({ textures: false });
      await remote.ready;
      requestRemote();
      while (remote.frames === before || remote.inFlight || remote.pending) await new Promise((r) => setTimeout(r, 10));
      if (remote.last && remote.last.id !== remote.id) throw new Error('stale frame');
    } else {
      await apply();
    }
    return { drawn, tilesLoaded: gl && gl.tex ? gl.tex.loaded : 0 };
  },
  snapshot() {
    if (S.render === 'client') drawNow();
    return snapshotCanvas().toDataURL('image/png');
  },
  // The atlas layout this GPU would use for `tiles` textures of res x res (throws if none fits).
  layout(tiles, res) { return gl.layout(tiles, res); },
  info() {
    return { renderer: gl ? gl.rendererName : null, software: gl ? gl.software : null, glError,
      render: S.render, maxTexture: gl && gl.maxTexture, maxLayers: gl && gl.maxLayers,
      layout: gl && gl.tex ? gl.tex.lay : null, hash: location.hash };
  },
  // Orbit continuously for `seconds`; frames per second actually shown (client: frames
  // drawn and read back, one per display refresh unless !paced; server: JPEG frames
  // received, decoded and drawn). draw_ms: client time per frame from draw to read-back.
  async benchmark(seconds = 5, degPerFrame = 1, paced = true) {
    const t0 = performance.now();
    let n = 0, drawMs = 0;
    if (S.render === 'server') {
      const before = remote.frames;
      await new Promise((resolve) => {
        const prev = remote.onframe;
        remote.onframe = (h) => {
          prev(h);
          if (performance.now() - t0 > seconds * 1000) { remote.onframe = prev; resolve(); return; }
          S.camera.orbit(degPerFrame * Math.PI / 180, 0); requestRemote();
        };
        // Two views in flight: the server renders one while the page decodes the other.
        S.camera.orbit(degPerFrame * Math.PI / 180, 0); requestRemote();
        S.camera.orbit(degPerFrame * Math.PI / 180, 0); requestRemote();
      });
      n = remote.frames - before;
    } else {
      // Reading one pixel back waits until the frame is really drawn (gl.finish() need not
      // in Chromium, whose GPU process runs behind the page); then wait for the next
      // display refresh, as an interactive page does.
      const px = new Uint8Array(4);
      while (performance.now() - t0 < seconds * 1000) {
        const t = performance.now();
        S.camera.orbit(degPerFrame * Math.PI / 180, 0);
        drawNow();
        gl.gl.readPixels(0, 0, 1, 1, gl.gl.RGBA, gl.gl.UNSIGNED_BYTE, px);
        drawMs += performance.now() - t;
        n++;
        if (paced) await new Promise((r) => requestAnimationFrame(r));
      }
    }
    const dt = (performance.now() - t0) / 1000;
    return { frames: n, seconds: dt, fps: n / dt, draw_ms: n ? drawMs / n : null, render: S.render,
      renderer: gl ? gl.rendererName : null, width: $('gl').width, height: $('gl').height };
  },
};
window.luxel.ready = main().catch((e) => { status(`error: ${e.message || e}`, true); throw e; });
