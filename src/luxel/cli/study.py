"""``luxel study ...``: the perception-study kit (see docs/study.md).

Subcommands: ``stimuli`` (bake and render a spec's images), ``pairs`` (search for pairs
imperceptible under the baseline shading), ``serve`` (the experiment server),
``simulate`` (simulated participants through the HTTP API), ``analyze`` (the statistics),
``report`` (Markdown and plots).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ._util import UsageError


def add_parser(sub, common: argparse.ArgumentParser) -> None:
    """Add ``study`` and its subcommands to ``sub``."""
    p = sub.add_parser("study", parents=[common], help="the perception study: stimuli, "
                       "experiment server, statistics",
                       description="Rerun and extend the paper's user study (section 3). "
                                   "See docs/study.md.")
    ss = p.add_subparsers(dest="study_command", required=True, metavar="STEP")

    s = ss.add_parser("stimuli", parents=[common], help="bake and render every image of a spec")
    s.add_argument("spec", help="the study spec (TOML)")
    s.add_argument("-o", "--out", required=True, metavar="STUDY_DIR",
                   help="the study directory (images, manifest.json, database)")

    s = ss.add_parser("pairs", parents=[common],
                      help="search seeded candidates for pairs imperceptible under the baseline")
    s.add_argument("spec", help="the study spec (TOML) with a [search] table")
    s.add_argument("-o", "--out", required=True, metavar="DIR", help="where the results go")

    s = ss.add_parser("serve", parents=[common], help="serve the experiment")
    s.add_argument("study_dir", metavar="STUDY_DIR")
    s.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default 127.0.0.1; put a TLS reverse proxy in front "
                        "for an online study, see docs/study.md)")
    s.add_argument("--port", type=int, default=8765, help="TCP port (default 8765; 0: any)")
    s.add_argument("--db", default=None, metavar="URL",
                   help="SQLAlchemy URL (default: sqlite in STUDY_DIR; e.g. "
                        "postgresql+psycopg://user@host/db)")
    s.add_argument("--admin-token", default=None,
                   help="token of the admin pages (default: STUDY_DIR/admin_token, created once)")
    s.add_argument("--allowed-host", action="append", default=None, metavar="HOST",
                   help="accept this Host header (behind a reverse proxy); repeatable")

    s = ss.add_parser("simulate", parents=[common],
                      help="simulated participants answering through the HTTP API")
    s.add_argument("study_dir", metavar="STUDY_DIR")
    s.add_argument("--participants", type=int, required=True, metavar="N")
    s.add_argument("--experiment", default="main", choices=("main", "pilot"))
    s.add_argument("--p-correct", default="", metavar="SH=P,...",
                   help="main: probability of a correct answer per shading (default 0.5)")
    s.add_argument("--p-same", default="", metavar="SH=P,...",
                   help="pilot: probability of answering 'same' per shading (default 0.5)")
    s.add_argument("--sd-logit", type=float, default=0.0,
                   help="sd of a per-participant offset on the logit scale (default 0)")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--url", default=None,
                   help="a running server (default: start one on STUDY_DIR's database)")
    s.add_argument("--db", default=None, metavar="URL", help="database when no --url")

    s = ss.add_parser("analyze", parents=[common], help="the statistics")
    s.add_argument("data", metavar="STUDY_DIR|DATA.csv")
    s.add_argument("--experiment", default=None, choices=("main", "pilot"))
    s.add_argument("--db", default=None, metavar="URL")
    s.add_argument("--subject", default=None, help="CSV: the subject column")
    s.add_argument("--within", default=None, help="CSV: the within-subject factor column")
    s.add_argument("--dv", default=None, help="CSV: the dependent variable column")
    s.add_argument("--json", action="store_true", help="print one JSON object")

    s = ss.add_parser("report", parents=[common], help="Markdown report with plots")
    s.add_argument("study_dir", metavar="STUDY_DIR")
    s.add_argument("--db", default=None, metavar="URL")
    s.add_argument("-o", "--out", default=None, help="report directory (default STUDY_DIR/report)")


def _probs(text: str, what: str) -> dict[str, float]:
    out = {}
    for part in filter(None, text.split(",")):
        k, _, v = part.partition("=")
        try:
            out[k.strip()] = float(v)
        except ValueError:
            raise UsageError(f"{what} must look like LS=0.5,AO=0.7, got {text!r}") from None
        if not 0 <= out[k.strip()] <= 1:
            raise UsageError(f"{what}: probabilities must be in [0, 1], got {v}")
    return out


def run(args: argparse.Namespace) -> int:
    """Dispatch to the study step; returns the exit status."""
    cmd = args.study_command
    if cmd == "stimuli":
        from ..study import load_spec, make_stimuli

        m = make_stimuli(load_spec(args.spec), args.out, progress=not args.quiet)
        print(f"luxel study stimuli: {len(m['images'])} images in {args.out}")
        return 0
    if cmd == "pairs":
        from ..study.pairs import search

        res = search(args.spec, args.out, progress=not args.quiet)
        print(f"luxel study pairs: {len(res['chosen'])} pairs chosen; {res['sheet']}, "
              f"{res['table']}")
        return 0
    if cmd == "serve":
        from ..study.server import Study, StudyServer, admin_token

        if not 0 <= args.port <= 65535:
            raise UsageError(f"--port must be in 0..65535, got {args.port}")
        d = Path(args.study_dir)
        study = Study(d, args.db, admin_token(d, args.admin_token))
        srv = StudyServer(study, args.host, args.port, args.allowed_host)
        print(f"luxel study serve: {srv.url}/?experiment=... ; admin: {srv.url}/admin/status "
              f"(token in {d / 'admin_token'} or --admin-token); Ctrl-C to stop", flush=True)
        try:
            srv.run()
        except KeyboardInterrupt:
            pass
        return 0
    if cmd == "simulate":
        from ..study.simulation import simulate
        from ..study.stimuli import load_manifest

        if args.participants < 1:
            raise UsageError("--participants must be >= 1")
        m = load_manifest(args.study_dir)
        kw = dict(p_correct=_probs(args.p_correct, "--p-correct"),
                  p_same=_probs(args.p_same, "--p-same"), seed=args.seed, sd_logit=args.sd_logit)
        if args.url:
            res = simulate(args.url, m, args.experiment, args.participants, **kw)
        else:
            from ..study.server import Study, StudyServer

            with StudyServer(Study(args.study_dir, args.db)) as srv:
                res = simulate(srv.url, m, args.experiment, args.participants, **kw)
        n = sum(len(r["answers"]) for r in res)
        print(f"luxel study simulate: {len(res)} participants, {n} answers acknowledged")
        return 0
    if cmd == "analyze":
        from ..study.analysis import analyze_path

        if Path(args.data).is_file() and not (args.subject and args.within and args.dv):
            raise UsageError("analyzing a CSV needs --subject, --within and --dv")
        res = analyze_path(args.data, args.experiment, args.db, args.subject, args.within,
                           args.dv)
        if args.json:
            json.dump(res, sys.stdout, indent=1, default=_jsonable)
            print()
        else:
            from ..study.report import text_summary

            print(text_summary(res))
        return 0
    if cmd == "report":
        from ..study.report import write_report

        out = write_report(args.study_dir, args.out, args.db)
        print(f"luxel study report: {out}")
        return 0
    raise UsageError(f"unknown study step {cmd!r}")


def _jsonable(o: object) -> object:
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)
