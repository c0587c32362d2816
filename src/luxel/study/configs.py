"""Particle configurations for the perception study: the paper's physical models and variants.

The paper's models (section 3, Figure 4) are table-tennis balls (40 mm in diameter) stacked
into a 4x4x4 cube of touching balls (64) and the same cube with its centre 8 removed (56).
Stimuli are *similar but not identical* configurations: balls inserted into hollow regions
(Figure 3: "an additional 15 particles"), removed or displaced. Every generator here is
seeded, returns a :class:`Config` (positions (N, 3) float64 in millimetres, one radius), and
never makes two balls overlap (centre distance >= 2 r, to 1e-9 relative).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import StudyError

#: Radius of a table-tennis ball, mm (40 mm diameter).
BALL_RADIUS_MM = 20.0
_EPS = 1e-9


@dataclass(frozen=True)
class Config:
    """A configuration of equal balls.

    positions : (N, 3) float64 centres, mm; radius : float, mm; name : label for messages.
    """

    positions: np.ndarray
    radius: float = BALL_RADIUS_MM
    name: str = ""

    def __post_init__(self) -> None:
        p = np.ascontiguousarray(self.positions, np.float64)
        if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0:
            raise StudyError(f"configuration {self.name!r}: positions must be (N, 3), N > 0, "
                             f"got {p.shape}")
        p.setflags(write=False)
        object.__setattr__(self, "positions", p)

    def __len__(self) -> int:
        return len(self.positions)

    def to_scene(self):
        """The configuration as a :class:`luxel.Scene` (one frame, float32)."""
        import luxel

        return luxel.Scene(luxel.Frame(self.positions, self.radius, where=self.name))

    def digest(self) -> str:
        """SHA-256 (hex) of the positions and radius: identifies the geometry in manifests."""
        import hashlib

        h = hashlib.sha256(np.round(self.positions, 9).tobytes())
        h.update(repr(round(self.radius, 9)).encode())
        return h.hexdigest()


def min_gap(positions: np.ndarray, radius: float) -> float:
    """Smallest centre distance minus 2 r over all pairs, mm (inf for one ball)."""
    p = np.asarray(positions, np.float64)
    if len(p) < 2:
        return float("inf")
    d = np.sqrt(((p[:, None, :] - p[None, :, :]) ** 2).sum(-1))
    d[np.diag_indices(len(p))] = np.inf
    return float(d.min() - 2.0 * radius)


def _lattice(n: int, spacing: float) -> np.ndarray:
    c = (np.arange(n) - (n - 1) / 2.0) * spacing
    x, y, z = np.meshgrid(c, c, c, indexing="ij")
    return np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)


def cube(n: int = 4, radius: float = BALL_RADIUS_MM) -> Config:
    """``n`` x ``n`` x ``n`` touching balls on a simple cubic lattice, centred on the origin."""
    if n < 1:
        raise StudyError(f"cube: n must be >= 1, got {n}")
    return Config(_lattice(n, 2.0 * radius), radius, f"cube{n}")


def hollow_cube(n: int = 4, radius: float = BALL_RADIUS_MM) -> Config:
    """:func:`cube` without its inner (n-2)^3 balls (n = 4: the paper's 56-ball model)."""
    p = _lattice(n, 2.0 * radius)
    inner = (np.abs(p) < (n - 2) * radius + _EPS).all(axis=1) if n > 2 else np.zeros(len(p), bool)
    return Config(p[~inner], radius, f"hollow_cube{n}")


def _free(p: np.ndarray, q: np.ndarray, r: float) -> bool:
    return len(p) == 0 or bool((((p - q) ** 2).sum(1) >= (2 * r) ** 2 * (1 - _EPS)).all())


def insert(base: Config, k: int, seed: int = 0, region: str = "inside") -> Config:
    """``base`` with ``k`` extra balls at free positions (no overlap), chosen by ``seed``.

    Candidates are the sites of the base's lattice (spacing 2 r, anchored at its lowest
    corner), then those of the half-step lattice (spacing r), restricted to ``region``: ``"inside"`` (within the bounding
    box: the hollow regions) or ``"outside"`` (one ball layer beyond it). They are visited in
    a seeded random order and taken while they overlap nothing; fewer than ``k`` free sites
    is an error.
    """
    r = base.radius
    p = base.positions
    lo, hi = p.min(0), p.max(0)
    pad = 0.0 if region == "inside" else 2 * r
    if region not in ("inside", "outside"):
        raise StudyError(f"insert: region must be 'inside' or 'outside', got {region!r}")
    rng = np.random.default_rng(seed)
    cands = []
    for step in (2 * r, r):  # the base's lattice first, then the half-step sites
        steps = [np.arange(lo[a] - pad, hi[a] + pad + _EPS, step) for a in range(3)]
        g = np.stack(np.meshgrid(*steps, indexing="ij"), -1).reshape(-1, 3)
        if region == "outside":
            g = g[~((g >= lo - _EPS) & (g <= hi + _EPS)).all(1)]
        cands.append(g[rng.permutation(len(g))])
    g = np.concatenate(cands)
    added: list[np.ndarray] = []
    for q in g:
        if len(added) == k:
            break
        allp = np.concatenate([p, np.array(added)]) if added else p
        if _free(allp, q, r):
            added.append(q)
    if len(added) < k:
        raise StudyError(f"insert: only {len(added)} free sites {region} {base.name!r}, "
                         f"asked for {k}")
    out = np.concatenate([p, np.array(added).reshape(-1, 3)])
    return Config(out, r, f"{base.name}+{k}(seed={seed})")


def remove(base: Config, k: int, seed: int = 0) -> Config:
    """``base`` without ``k`` of its balls, chosen by ``seed``."""
    if not 0 <= k < len(base):
        raise StudyError(f"remove: k must be in [0, {len(base) - 1}], got {k}")
    keep = np.sort(np.random.default_rng(seed).permutation(len(base))[k:])
    return Config(base.positions[keep], base.radius, f"{base.name}-{k}(seed={seed})")


def displace(base: Config, k: int, distance: float, seed: int = 0, tries: int = 200) -> Config:
    """``base`` with ``k`` balls each moved by ``distance`` mm in a random direction, the
    move accepted only where it overlaps nothing (up to ``tries`` directions per ball)."""
    if not 0 <= k <= len(base):
        raise StudyError(f"displace: k must be in [0, {len(base)}], got {k}")
    rng = np.random.default_rng(seed)
    p = base.positions.copy()
    moved = 0
    for i in rng.permutation(len(base)):
        if moved == k:
            break
        others = np.delete(p, i, axis=0)
        for _ in range(tries):
            v = rng.normal(size=3)
            q = p[i] + distance * v / np.linalg.norm(v)
            if _free(others, q, base.radius):
                p[i] = q
                moved += 1
                break
    if moved < k:
        raise StudyError(f"displace: could move only {moved} of {k} balls of {base.name!r} "
                         f"by {distance} mm without overlap")
    return Config(p, base.radius, f"{base.name}~{k}x{distance:g}(seed={seed})")


def from_file(path: str, frame: int = 0, radius: float | None = None) -> Config:
    """Frame ``frame`` of any particle file luxel reads; ``radius`` overrides the file's
    (the file's radii must be equal otherwise)."""
    import luxel

    f = luxel.read(path)[frame]
    radii = np.asarray(f.radii, np.float64)
    if radius is None:
        if not np.allclose(radii, radii[0]):
            raise StudyError(f"{path}: the study needs equal radii (got {radii.min()} to "
                             f"{radii.max()}); give radius = ... in the spec")
        radius = float(radii[0])
    return Config(np.asarray(f.positions, np.float64), float(radius), str(path))
