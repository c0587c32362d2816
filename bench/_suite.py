"""The bake's quality suite: per scene and model, RMSE at given sample counts against the
49-independent-samples bar, and time against the straightforward tracer (``_straight``).

Used by ``bench/bench_bake.py --suite``. Definitions (docs/baking.md, "The quality suite"):

* reference: the straightforward tracer on a random subset of particles (``--suite-subset``, all
  of a smaller scene) with ``n_ref`` independent samples per texel (seed 7777), which also
  gives each texel's one-sample variance s^2;
* the bar: RMSE of 49 independent samples per texel, sqrt(mean(s^2) / 49) — the expected
  value, exactly, of what a draw of 49 would give (no noise of its own);
* ours: luxel's bake (``chunk_textures``; the gather's pre-pass baked over the whole frame)
  at the recipe's counts, RMSE against the reference with the reference's own noise taken
  out: sqrt(mean((ours - ref)^2) - mean(s^2) / n_ref), the mean over ``seeds``;
* unburied texels: on scenes with overlaps the same ratio over the texels wholly outside
  other spheres only, whose meaning does not depend on how buried samples count;
* time: single-threaded, on ``ranges`` contiguous runs of particles spread through the frame,
  luxel at the recipe against the straightforward tracer at 49 samples, interleaved, the
  minimum of ``reps``; both scaled to the whole frame, the gather's pre-pass (timed on the
  whole frame, single-threaded) added to luxel's.

Seeds: 1..3 on a subset of 96 particles, more on the smaller scenes (:func:`seeds_for`).
"""

from __future__ import annotations

import hashlib
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

import _straight
from luxel import accel
from luxel.baking import (AmbientOcclusion, DiffuseInterreflection, Recipe, Sun, as_prepass,
                          chunk_textures, neighbours_for)
from luxel.config import threads

RES = 16
SUN = Sun((0.3, -0.4, 0.87), 2.0)
#: The rows of the suite: name -> (model, estimator).
MODELS = {
    "AO": (AmbientOcclusion(), None),
    "DI sky, gather": (DiffuseInterreflection(3, 0.8), "gather"),
    "DI sky, path": (DiffuseInterreflection(3, 0.8), "path"),
    "DI sun, gather": (DiffuseInterreflection(3, 0.8, sun=SUN), "gather"),
    "DI sun, path": (DiffuseInterreflection(3, 0.8, sun=SUN), "path"),
}
N_REF = {"ao": 1024, "di": 256}
BAR = 49
CACHE = Path.home() / ".cache" / "luxel" / "bench-suite"


def _digest(*parts: bytes) -> str:
    h = hashlib.sha1()
    for p in parts:
        h.update(p)
    return h.hexdigest()[:16]


class SceneBench:
    """One scene's frame, both acceleration structures, the quality subset, the timing
    ranges and the per-model references (cached on disk by content)."""

    def __init__(self, name: str, frame, subset: int, ranges: int, run: int) -> None:
        self.name = name
        self.frame = frame
        self.n = n = len(frame)
        self.acc = accel.build(frame)
        self._nbs = {m.name: neighbours_for(self.acc, m)
                     for m in (AmbientOcclusion(), DiffuseInterreflection())}
        self.grid = _straight.build_grid(frame.positions, frame.radii)
        rng = np.random.default_rng(0)
        self.idx = np.arange(n) if n <= subset else np.sort(rng.choice(n, subset, replace=False))
        if n <= ranges * run:
            self.runs = [(0, n)]
        else:
            starts = np.linspace(0, n - run, ranges).astype(int)
            self.runs = [(int(s), int(s) + run) for s in starts]
        self.timed = np.concatenate([np.arange(s, e) for s, e in self.runs])
        self.key = _digest(frame.positions.tobytes(), frame.radii.tobytes(), self.idx.tobytes(),
                           Path(_straight.__file__).read_bytes())
        # Texels wholly outside other spheres: their meaning (the mean over the texel's area)
        # is the same whether buried samples count as dark or are left out (issue 13).
        self.clear = _straight.buried_fraction(self.grid, self.idx, RES) == 0.0
        self.overlaps = not bool(self.clear.all())
        self._refs: dict[str, tuple[np.ndarray, np.ndarray, int]] = {}
        self._prepass: dict[tuple, tuple[np.ndarray, float]] = {}

    def reference(self, model) -> tuple[np.ndarray, np.ndarray, int]:
        """(mean, one-sample variance, n_ref) of the straightforward tracer on the subset."""
        mk = repr(model.to_dict())
        if mk not in self._refs:
            nref = N_REF[model.name]
            path = CACHE / f"{self.name}-{self.key}-{_digest(mk.encode())}-{nref}.npz"
            if path.exists():
                z = np.load(path)
                self._refs[mk] = (z["mean"], z["var"], nref)
            else:
                mean, var, _ = _straight.textures(self.grid, self.idx, RES, nref, 7777, model)
                CACHE.mkdir(parents=True, exist_ok=True)
                np.savez(path, mean=mean, var=var)
                self._refs[mk] = (mean, var, nref)
        return self._refs[mk]

    def bar(self, model, clear: bool = False) -> float:
        """The bar's RMSE over every texel of the subset (or the unburied ones)."""
        _, var, _ = self.reference(model)
        return math.sqrt(float(np.mean(var[self.clear] if clear else var)) / BAR)

    def prepass(self, recipe: Recipe) -> tuple[np.ndarray, float]:
        """The gather's pre-pass over the whole frame (as the bake reads it) and its seconds."""
        pre = recipe.prepass()
        k = (repr(pre.params(False)),)
        if k not in self._prepass:
            t = time.perf_counter()
            tex = chunk_textures(self.acc, pre, 0, self.n, self._nbs[recipe.model.name])[0]
            self._prepass[k] = (as_prepass(tex), time.perf_counter() - t)
        return self._prepass[k]

    def ours(self, recipe: Recipe, idx: np.ndarray) -> np.ndarray:
        """luxel's textures (len(idx), RES, RES) of particles ``idx`` (one call per particle)."""
        nb = self._nbs[recipe.model.name]
        prev = self.prepass(recipe)[0] if recipe.gathers else None
        return np.concatenate([chunk_textures(self.acc, recipe, int(p), int(p) + 1, nb, prev)[0]
                               for p in idx])

    def rmse(self, recipe: Recipe, seeds=(1, 2, 3)) -> tuple[float, float, float]:
        """RMSE of the recipe (the mean over ``seeds``) against the truth, the reference's
        noise taken out; its standard error (the spread over the seeds / sqrt(seeds)); the
        same RMSE over the unburied texels only."""
        mean, var, nref = self.reference(recipe.model)
        noise = float(np.mean(var)) / nref
        noise_c = float(np.mean(var[self.clear])) / nref
        out, out_c = [], []
        for s in seeds:
            r = replace(recipe, seed=s)
            d2 = (self.ours(r, self.idx) - mean) ** 2
            out.append(math.sqrt(max(float(np.mean(d2)) - noise, 0.0)))
            out_c.append(math.sqrt(max(float(np.mean(d2[self.clear])) - noise_c, 0.0)))
        se = float(np.std(out, ddof=1) / math.sqrt(len(out))) if len(out) > 1 else math.nan
        return float(np.mean(out)), se, float(np.mean(out_c))

    def times(self, recipe: Recipe, reps: int = 2) -> tuple[float, float]:
        """(luxel seconds, straightforward seconds at 49 samples) for the whole frame, one thread."""
        nb = self._nbs[recipe.model.name]
        prev, t_pre = self.prepass(recipe) if recipe.gathers else (None, 0.0)
        chunk_textures(self.acc, recipe, 0, 1, nb, prev)  # compiled
        _straight.textures(self.grid, self.timed[:1], RES, 2, 1, recipe.model)
        t_ours, t_str = [], []
        for _ in range(reps):
            t = time.perf_counter()
            for s, e in self.runs:
                chunk_textures(self.acc, recipe, s, e, nb, prev)
            t_ours.append(time.perf_counter() - t)
            t = time.perf_counter()
            _straight.textures(self.grid, self.timed, RES, BAR, 1, recipe.model)
            t_str.append(time.perf_counter() - t)
        scale = self.n / len(self.timed)
        return min(t_ours) * scale + t_pre, min(t_str) * scale


def recipe(row: str, samples: int | None = None, prepass: int | None = None,
           counts: str | None = None, denoise: float | None = None,
           ao_estimator: str | None = None) -> Recipe:
    """The recipe of a suite row at the given counts (None: luxel's defaults)."""
    model, est = MODELS[row]
    return Recipe(model, RES, samples, est, prepass if est == "gather" else None,
                  counts=counts, denoise=denoise, ao_estimator=ao_estimator)


def parse_count(v: str) -> tuple:
    """A --sweep value: "S", "P+S" (the gather), optionally ":RULE", ":KAPPA" and ":EST" (AO:
    e.g. "24:neighbours:0.5", "24::0.5", "16:neighbours:0.5:split"; "default:::rays" for the
    default sampling of an estimator) -> (samples, prepass, counts, denoise, ao_estimator)."""
    parts = v.strip().split(":")
    head = parts[0]
    smp, pre = ((int(head.split("+")[1]), int(head.split("+")[0])) if "+" in head
                else ((None if head == "default" else int(head)), None))
    counts = parts[1] if len(parts) > 1 and parts[1] else None
    denoise = float(parts[2]) if len(parts) > 2 and parts[2] else None
    est = parts[3] if len(parts) > 3 and parts[3] else None
    return smp, pre, counts, denoise, est


def label(r: Recipe) -> str:
    """The sample counts of a recipe as the tables print them."""
    s = f"{r.prepass_samples} + {r.samples}" if r.gathers else str(r.samples)
    if r.counts != "uniform":
        s += f" by {r.counts}"
    if r.denoise:
        s += f", shrink {r.denoise:g}"
    if r.ao_estimator == "split":
        s += ", split"
    return s


def seeds_for(sb: SceneBench) -> tuple[int, ...]:
    """Seeds 1..k, k = 3 on a subset of ~96 particles and more on a smaller scene (up to 16
    for the pair), so that every RMSE averages a similar number of independent particles."""
    return tuple(range(1, 1 + max(3, min(16, math.ceil(288 / len(sb.idx))))))


def run_scene(sb: SceneBench, rows, counts: dict[str, list[tuple]], timing: bool,
              seeds=None, quality: bool = True):
    """Table rows [scene, N, model, samples, RMSE, bar, ratio ± its standard error, meets,
    (ours s, straight s,
    speed-up)] for each row and each (samples, prepass, counts, denoise) in counts[row]
    (default: luxel's defaults). The pre-pass runs single-threaded, so its recorded time is the timing's."""
    out = []
    seeds = seeds or seeds_for(sb)
    with threads(1):
        for row in rows:
            for spec in counts.get(row, [(None, None, None, None)]):
                r = recipe(row, *spec)
                s = label(r)
                if quality:
                    q, se, qc = sb.rmse(r, seeds)
                    bar = sb.bar(r.model)
                    clear = f"{qc / sb.bar(r.model, True):.3f}" if sb.overlaps else "-"
                    line = [sb.name, sb.n, row, s, f"{q:.5f}", f"{bar:.5f}",
                            f"{q / bar:.3f} ± {se / bar:.3f}", "yes" if q <= bar else "NO", clear]
                else:
                    line = [sb.name, sb.n, row, s] + ["-"] * 5
                if timing:
                    t_o, t_s = sb.times(r)
                    line += [f"{t_o:.1f}", f"{t_s:.1f}", f"{t_s / t_o:.2f}"]
                out.append(line)
    return out
