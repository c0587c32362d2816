// bake.js — what the page needs to know about a bake running in the background
// (`luxel view FILE`): which chunks are done, which atlas layers hold new ones, and the
// words for the readout. Pure functions; viewer.js polls /api/status and uploads.

// Tile index of a particle the bake has not reached yet (luxel/view/data.py PENDING_TILE):
// lit with Phong + shadows in plt mode.
export const PENDING = 0xFFFFFFFE;

// (n_chunks,) Uint8Array per chunk: 0 pending, 1 preview (textures the real bake replaces:
// luxel/view/preview.py), 2 baked; from the server's `state` digits, else from the tiles
// (a chunk's first particle has one).
export function doneChunks(tile, meta) {
  const cs = meta.partial.chunk_size, n = tile.length, done = new Uint8Array(meta.partial.n_chunks);
  const st = meta.partial.state;
  for (let c = 0; c < done.length; c++) {
    done[c] = st ? st.charCodeAt(c) - 48 : (c * cs < n && tile[c * cs] !== PENDING ? 2 : 0);
  }
  return done;
}

// The chunks done now, and the sorted atlas layers (of `per` tiles each) holding chunks
// that were not done in `before`.
export function newLayers(tile, meta, before, per) {
  const done = doneChunks(tile, meta), cs = meta.partial.chunk_size;
  const layers = new Set();
  for (let c = 0; c < done.length; c++) {
    if (done[c] > before[c]) {
      layers.add(Math.floor(c * cs / per));
      layers.add(Math.floor(Math.min(tile.length - 1, (c + 1) * cs - 1) / per));
    }
  }
  return { done, layers: [...layers].sort((a, b) => a - b) };
}

// The readout: "baking ambient occlusion: 37 / 122 chunks (30 %)" and the like.
export function describeBake(b, frame, warmReady) {
  if (!b) return '';
  const f = b.frames[frame];
  const what = b.model === 'di' ? 'diffuse interreflection' : 'ambient occlusion';
  if (f.error) return `bake of frame ${frame + 1} failed: ${f.error}`;
  if (f.complete) {
    const left = b.frames.filter((x) => !x.complete).length;
    return left ? `${what} baked; ${left} frame(s) to go` : `${what} baked`;
  }
  if (f.n_chunks === null) return b.baking === null && !warmReady ? `${what}: starts after the warm-up` : `${what}: starting`;
  const pct = Math.floor(100 * f.chunks_done / f.n_chunks);
  const pre = f.prepass_chunks_done !== undefined && f.prepass_chunks_done < f.n_chunks
    ? ` (pre-pass ${f.prepass_chunks_done}/${f.n_chunks})` : '';
  const pv = f.preview_chunks_done !== undefined && f.chunks_done < f.n_chunks
    ? `; preview at ${f.preview_samples} sample${f.preview_samples === 1 ? '' : 's'} per texel: ` +
      `${f.preview_chunks_done} / ${f.n_chunks}` : '';
  return `baking ${what}: ${f.chunks_done} / ${f.n_chunks} chunks (${pct} %)${pre}${pv}`;
}

// What the page waits for while the server warms up (/api/status "warmup").
export function waitText(warm) {
  return `The server is preparing its renderer: ${warm.step} (step ${warm.done + 1} of ` +
    `${warm.total}, ${warm.seconds.toFixed(0)} s). Kernels are compiled once per machine and ` +
    'luxel version, then loaded in about a second.';
}
