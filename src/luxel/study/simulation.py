"""``luxel study simulate``: simulated participants answering through the real HTTP API.

Each participant is a thread with its own seeded generator. In the main experiment it
answers correctly with probability ``p_correct[shading]`` (on the logit scale shifted by a
per-participant normal offset of sd ``sd_logit``); in the pilot it answers "same" to a
different pair with probability ``p_same[shading]``. Response times are log-normal
(median ``rt_median_ms``). Each decision's random numbers are keyed by the participant's
seed and the image pair, so a simulation is reproducible whatever order and sides the
server drew. The analysis must then recover the known effect.
"""

from __future__ import annotations

import hashlib
import json
import math
import threading
import urllib.error
import urllib.request
from typing import Any

import numpy as np

from .configs import StudyError


class Client:
    """A minimal JSON client of the study API (``urllib``; one per participant)."""

    def __init__(self, base: str, token: str | None = None) -> None:
        self.base, self.token = base.rstrip("/"), token

    def call(self, method: str, path: str, body: Any = None) -> tuple[int, Any]:
        """(status, decoded JSON) of one request; 4xx/5xx are returned, not raised."""
        data = None if body is None else json.dumps(body).encode()
        r = urllib.request.Request(self.base + path, data=data, method=method,
                                   headers={"Content-Type": "application/json"})
        if self.token:
            r.add_header("X-Session-Token", self.token)
        try:
            with urllib.request.urlopen(r, timeout=60) as f:
                return f.status, json.loads(f.read() or b"null")
        except urllib.error.HTTPError as e:
            raw = e.read()
            try:
                return e.code, json.loads(raw)
            except json.JSONDecodeError:
                return e.code, {"error": raw.decode(errors="replace")}


def _ok(status: int, body: Any, what: str) -> Any:
    if status >= 400:
        raise StudyError(f"simulated participant: {what} failed with {status}: {body}")
    return body


def participant(base: str, experiment: str, pid: str, seed: int, p_correct: dict[str, float],
                p_same: dict[str, float], truth: dict[tuple[str, str], tuple[str, str]],
                sd_logit: float = 0.0,
                rt_median_ms: float = 1500.0) -> dict[str, Any]:
    """Run one simulated participant to the end; returns its session id and answers
    acknowledged by the server (trial id -> answer)."""
    rng = np.random.default_rng([seed, 0x5111])
    c = Client(base)
    s = _ok(*c.call("POST", "/api/sessions", {"experiment": experiment, "participant_id": pid}),
            "create session")
    c.token = s["token"]
    sid = s["session"]
    _ok(*c.call("POST", f"/api/sessions/{sid}/consent", {"consent": True}), "consent")
    _ok(*c.call("POST", f"/api/sessions/{sid}/demographics",
                {"sex": str(rng.choice(["female", "male"])), "vision": "normal",
                 "graphics_experience": "some", "screen": {"width": 1920, "height": 1200},
                 "user_agent": "luxel-simulate"}), "demographics")
    offset = float(rng.normal(0.0, sd_logit)) if sd_logit > 0 else 0.0
    acked: dict[str, str] = {}
    while True:
        nxt = _ok(*c.call("GET", f"/api/sessions/{sid}/trial"), "next trial")
        if nxt["done"]:
            break
        t = nxt["trial"]
        sh, target = truth[(t["left"], t["right"])]
        u, z = _keyed(seed, t["left"], t["right"])
        if experiment == "main":
            ok = u < _shift(p_correct.get(sh, 0.5), offset)
            ans = target if ok else ("right" if target == "left" else "left")
        else:
            ans = "same" if u < _shift(p_same.get(sh, 0.5), offset) else "different"
        rt = float(rt_median_ms * math.exp(0.4 * z))
        _ok(*c.call("POST", f"/api/sessions/{sid}/answers",
                    {"trial": t["id"], "answer": ans, "rt_ms": rt}), "answer")
        acked[t["id"]] = ans
    return {"session": sid, "participant_id": pid, "answers": acked}


def _keyed(seed: int, a: str, b: str) -> tuple[float, float]:
    """A uniform in [0, 1) and a standard normal keyed by the participant's seed and the
    image pair (not by the order or sides the server chose): answers are reproducible."""
    k = hashlib.sha256(f"{seed}|{min(a, b)}|{max(a, b)}".encode()).digest()
    g = np.random.default_rng(list(k[:16]))
    return float(g.random()), float(g.normal())


def _shift(p: float, offset: float) -> float:
    if offset == 0.0 or p <= 0.0 or p >= 1.0:
        return p
    z = math.log(p / (1 - p)) + offset
    return 1.0 / (1.0 + math.exp(-z))


def truth_map(manifest: dict) -> dict[tuple[str, str], tuple[str, str]]:
    """(left URL, right URL) -> (shading, side of the true configuration) for every image
    pair of the manifest: the simulated observer's stand-in for looking at the reference
    (the server never tells the page which side is right)."""
    from .design import image_url

    out: dict[tuple[str, str], tuple[str, str]] = {}
    stim = manifest["stimuli"]
    for pr in manifest["pairs"].values():
        for v in pr["views"]:
            for li in pr["lights"]:
                for sh in manifest["shadings"]:
                    ka = stim.get(f"{pr['a']}|{v}|{li}|{sh}")
                    kb = stim.get(f"{pr['b']}|{v}|{li}|{sh}")
                    if ka is not None and kb is not None:
                        a, b = image_url(ka), image_url(kb)
                        out[(b, a)] = (sh, "right")
                        out[(a, b)] = (sh, "left")
    return out


def simulate(base: str, manifest: dict, experiment: str, participants: int,
             p_correct: dict[str, float] | None = None, p_same: dict[str, float] | None = None,
             seed: int = 0, sd_logit: float = 0.0, concurrency: int | None = None,
             prefix: str = "sim") -> list[dict[str, Any]]:
    """Run ``participants`` simulated participants against the server at ``base``, up to
    ``concurrency`` at once (default: all); returns each one's acknowledged answers.
    Participant ids are ``{prefix}-{seed}-{i}``."""
    truth = truth_map(manifest)
    results: list[dict[str, Any] | None] = [None] * participants
    errors: list[BaseException] = []
    sem = threading.Semaphore(concurrency or participants)

    def one(i: int) -> None:
        with sem:
            try:
                results[i] = participant(base, experiment, f"{prefix}-{seed}-{i}", seed * 100003 + i,
                                         p_correct or {}, p_same or {}, truth, sd_logit)
            except BaseException as exc:  # noqa: BLE001 - collected and re-raised below
                errors.append(exc)

    threads = [threading.Thread(target=one, args=(i,)) for i in range(participants)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if errors:
        raise errors[0]
    return [r for r in results if r is not None]
