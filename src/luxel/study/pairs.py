"""``luxel study pairs``: search for pairs that the baseline shading hides and the test
shadings show — the pilot's selection, done by the computer first.

The spec's ``[search]`` table names a base configuration, a generator of variants
(``insert`` / ``remove`` / ``displace`` with a range of ``k``), how many seeded
candidates to draw (each a variant, a viewpoint and a light; viewpoints and lights are the
spec's plus seeded random ones), the ``baseline`` shading and the ``test`` shadings. A
candidate passes when its two baseline images are *imperceptible*: with ``metric =
"identical"`` (the paper's definition) every pixel of the difference of the two 8-bit
images is zero; with ``"rmse"`` (8-bit levels) or ``"dssim"`` (1 - SSIM, scikit-image,
on the luminance) it is at most ``threshold``, and the value is reported. Passing
candidates are ranked by their RMSE under the test shadings (mean over them), the ``choose``
best are kept. Written to OUT: ``pairs.json`` (every candidate, its statistics under every
shading), ``pairs.toml`` (the chosen pairs as spec tables to paste into a study spec),
``contact_sheet.png`` (a row per chosen pair: both images and their difference x4 per
shading) and the images under ``images/``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from . import configs as C
from .configs import StudyError
from .spec import Light, Spec, View, load
from .stimuli import _job, render_job

METRICS = ("identical", "rmse", "dssim")


def _unit(v: np.ndarray) -> tuple[float, float, float]:
    v = v / np.linalg.norm(v)
    return (round(float(v[0]), 4), round(float(v[1]), 4), round(float(v[2]), 4))


def diff_stats(a: np.ndarray, b: np.ndarray) -> dict[str, float]:
    """Differences of two (H, W, 3) uint8 images: max |a - b| (levels), pixels that differ,
    mean |a - b|, RMSE (levels) and 1 - SSIM of the luminance (scikit-image)."""
    from skimage.metrics import structural_similarity

    d = np.abs(a.astype(np.int32) - b.astype(np.int32))
    la = a.astype(np.float64) @ [0.2126, 0.7152, 0.0722]
    lb = b.astype(np.float64) @ [0.2126, 0.7152, 0.0722]
    win = min(7, min(a.shape[:2]) // 2 * 2 - 1)
    return {"max": int(d.max()), "pixels": int((d.max(axis=2) > 0).sum()),
            "mean": float(d.mean()), "rmse": float(np.sqrt((d.astype(np.float64) ** 2).mean())),
            "dssim": float(1.0 - structural_similarity(la, lb, data_range=255.0, win_size=win))}


def _passes(st: dict[str, float], metric: str, threshold: float) -> bool:
    if metric == "identical":
        return st["max"] == 0
    return st[metric] <= threshold


def _search_table(spec: Spec) -> dict[str, Any]:
    import tomllib

    doc = tomllib.loads(spec.path.read_text(encoding="utf-8"))
    t = doc.get("search")
    if not isinstance(t, dict):
        raise StudyError(f"{spec.path}: `luxel study pairs` needs a [search] table")
    for k in ("base", "baseline", "test"):
        if k not in t:
            raise StudyError(f"{spec.path}: [search] needs {k} = ...")
    if t["base"] not in spec.configurations:
        raise StudyError(f"{spec.path}: [search] base {t['base']!r} is not a configuration")
    for s in [t["baseline"], *t["test"]]:
        if s not in spec.shadings:
            raise StudyError(f"{spec.path}: [search] unknown shading {s!r}")
    if t.get("generator", "insert") not in ("insert", "remove", "displace"):
        raise StudyError(f"{spec.path}: [search] generator must be insert, remove or displace")
    if t.get("metric", "identical") not in METRICS:
        raise StudyError(f"{spec.path}: [search] metric must be one of {METRICS}")
    return t


def _variant(base: C.Config, t: dict, k: int, seed: int) -> C.Config:
    g = t.get("generator", "insert")
    if g == "insert":
        return C.insert(base, k, seed, str(t.get("region", "inside")))
    if g == "remove":
        return C.remove(base, k, seed)
    return C.displace(base, k, float(t.get("distance", base.radius / 4)), seed)


def search(spec_path: str | Path, out: str | Path, progress: bool = True) -> dict[str, Any]:
    """Run the search of the spec's ``[search]`` table into ``out``; returns the summary
    (``chosen``, ``candidates``, and the paths ``sheet``, ``table``, ``snippet``)."""
    import luxel
    from PIL import Image

    spec = load(spec_path)
    t = _search_table(spec)
    o = Path(out)
    (o / "images").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng([int(t.get("seed", 0)), 0x9A125])
    views = list(spec.views.values())
    for i in range(int(t.get("views", 4))):
        el = rng.uniform(0.15, 0.8)  # looking down at the configuration
        az = rng.uniform(0, 2 * math.pi)
        views.append(View(f"sv{i}", _unit(np.array([-math.cos(az), -math.sin(az), -el]))))
    lights = list(spec.lights.values())
    for i in range(int(t.get("lights", 2))):
        v = rng.normal(size=3)
        v[2] = abs(v[2]) + 0.3
        lights.append(Light(f"sl{i}", _unit(v)))
    k_lo, k_hi = (list(t.get("k", [1, 4])) * 2)[:2] if isinstance(t.get("k"), list) else \
        (int(t.get("k", 1)),) * 2
    base = spec.config(t["base"])
    shadings = [t["baseline"], *t["test"]]
    manifest: dict[str, Any] = {"bakes": {}}
    cache: dict[str, np.ndarray] = {}

    def image(cfg: C.Config, view: View, light: Light, sh: str) -> tuple[str, np.ndarray]:
        j = _job(spec, cfg, view, light, spec.shadings[sh], "candidate")
        if j.key not in cache:
            f = o / "images" / f"{j.key}.png"
            exp = float(spec.shadings[sh].params.get("exposure", 1.0))
            luxel.write_png(f, render_job(spec, cfg, j, o, manifest), exposure=exp)
            cache[j.key] = np.asarray(Image.open(f).convert("RGB"))
        return j.key, cache[j.key]

    metric, thr = str(t.get("metric", "identical")), float(t.get("threshold", 0.0))
    n = int(t.get("candidates", 20))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n, desc="pairs", unit="cand")
    rows = []
    for i in range(n):
        k = int(rng.integers(k_lo, k_hi + 1))
        cseed = int(rng.integers(0, 2**31))
        view, light = views[int(rng.integers(len(views)))], lights[int(rng.integers(len(lights)))]
        try:
            var = _variant(base, t, k, cseed)
        except StudyError as exc:
            rows.append({"candidate": i, "k": k, "seed": cseed, "skipped": str(exc)})
            continue
        row: dict[str, Any] = {"candidate": i, "k": k, "seed": cseed, "view": dataclasses.asdict(view),
                               "light": dataclasses.asdict(light), "stats": {}, "images": {}}
        ka, a = image(base, view, light, t["baseline"])
        kb, b = image(var, view, light, t["baseline"])
        row["stats"][t["baseline"]] = diff_stats(a, b)
        row["images"][t["baseline"]] = [ka, kb]
        row["imperceptible"] = _passes(row["stats"][t["baseline"]], metric, thr)
        if row["imperceptible"]:
            for s in t["test"]:
                ka, a = image(base, view, light, s)
                kb, b = image(var, view, light, s)
                row["stats"][s] = diff_stats(a, b)
                row["images"][s] = [ka, kb]
            row["score"] = float(np.mean([row["stats"][s]["rmse"] for s in t["test"]]))
        rows.append(row)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    ok = sorted((r for r in rows if r.get("imperceptible")), key=lambda r: -r["score"])
    chosen = ok[:int(t.get("choose", 10))]
    for r in rows:
        r["chosen"] = r in chosen
    summary = {"spec": str(spec.path), "base": t["base"], "generator": t.get("generator", "insert"),
               "metric": metric, "threshold": thr, "baseline": t["baseline"], "test": t["test"],
               "evaluated": len(rows), "imperceptible": len(ok),
               "chosen": [r["candidate"] for r in chosen], "candidates": rows}
    (o / "pairs.json").write_text(json.dumps(summary, indent=1))
    (o / "pairs.toml").write_text(_snippet(t, chosen))
    _sheet(o, chosen, shadings, cache)
    summary.update(sheet=str(o / "contact_sheet.png"), table=str(o / "pairs.json"),
                   snippet=str(o / "pairs.toml"))
    return summary


def _snippet(t: dict, chosen: list[dict]) -> str:
    L = ["# Chosen by `luxel study pairs`: paste into a study spec.\n"]
    for r in chosen:
        c, v, li = f"{t['base']}~c{r['candidate']}", r["view"], r["light"]
        L += ["[[configuration]]", f'name = "{c}"', f'generator = "{t.get("generator", "insert")}"',
              f'base = "{t["base"]}"', f"k = {r['k']}", f"seed = {r['seed']}"]
        if t.get("generator", "insert") == "insert":
            L.append(f'region = "{t.get("region", "inside")}"')
        if "distance" in t:
            L.append(f"distance = {float(t['distance'])}")
        L += ["", "[[view]]", f'name = "c{r["candidate"]}-{v["name"]}"',
              f"direction = {list(v['direction'])}", f"fov = {v['fov']}", "",
              "[[light]]", f'name = "c{r["candidate"]}-{li["name"]}"',
              f"direction = {list(li['direction'])}", "",
              "[[pair]]", f'name = "c{r["candidate"]}"', f'a = "{t["base"]}"', f'b = "{c}"',
              f'views = ["c{r["candidate"]}-{v["name"]}"]',
              f'lights = ["c{r["candidate"]}-{li["name"]}"]', ""]
    return "\n".join(L)


def _sheet(o: Path, chosen: list[dict], shadings: list[str], cache: dict) -> None:
    from PIL import Image, ImageDraw

    if not chosen:
        Image.new("RGB", (400, 40), "white").save(o / "contact_sheet.png")
        return
    h, w = next(iter(cache.values())).shape[:2]
    pad = 18
    sheet = Image.new("RGB", (len(shadings) * 3 * w, len(chosen) * (h + pad)), "white")
    draw = ImageDraw.Draw(sheet)
    for i, r in enumerate(chosen):
        y = i * (h + pad)
        for j, s in enumerate(shadings):
            a, b = (cache[k] for k in r["images"][s])
            d = np.clip(np.abs(a.astype(np.int32) - b.astype(np.int32)) * 4, 0, 255)
            for m, im in enumerate((a, b, 255 - d.astype(np.uint8))):
                sheet.paste(Image.fromarray(im), ((3 * j + m) * w, y + pad))
            st = r["stats"][s]
            draw.text((3 * j * w + 2, y + 2), f"c{r['candidate']} {s}: max {st['max']}, "
                      f"{st['pixels']} px, rmse {st['rmse']:.2f}", fill=(0, 0, 0))
    sheet.save(o / "contact_sheet.png")
