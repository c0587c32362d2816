"""The study database, through SQLAlchemy Core: SQLite (WAL) by default, PostgreSQL by URL.

Tables: ``sessions`` (one per participant and experiment: seed, secret-token hash,
consent, demographics, client), ``trials`` (the realized list, stored with the session
before the first trial is served) and ``answers`` (one row per trial at most: the primary
key is the trial id, so a second answer cannot be stored even by a race). Every write is
one transaction, committed before the server replies.
"""

from __future__ import annotations

import datetime as dt
import hashlib
from pathlib import Path
from typing import Any

import sqlalchemy as sa

metadata = sa.MetaData()

sessions = sa.Table(
    "sessions", metadata,
    sa.Column("id", sa.String(32), primary_key=True),
    sa.Column("token_sha256", sa.String(64), nullable=False),
    sa.Column("experiment", sa.String(16), nullable=False),
    sa.Column("participant_id", sa.String(128), nullable=True),
    sa.Column("seed", sa.BigInteger, nullable=False),
    sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    sa.Column("consent_at", sa.DateTime(timezone=True), nullable=True),
    sa.Column("demographics", sa.JSON, nullable=True),
    sa.Column("client", sa.JSON, nullable=True),
    sa.Column("completed_at", sa.DateTime(timezone=True), nullable=True),
    sa.UniqueConstraint("experiment", "participant_id", name="one_session_per_participant"),
)

trials = sa.Table(
    "trials", metadata,
    sa.Column("id", sa.String(32), primary_key=True),
    sa.Column("session_id", sa.String(32), sa.ForeignKey("sessions.id"), nullable=False,
              index=True),
    sa.Column("idx", sa.Integer, nullable=False),
    sa.Column("kind", sa.String(16), nullable=False),
    sa.Column("pair", sa.String(128), nullable=False),
    sa.Column("view", sa.String(128), nullable=False),
    sa.Column("light", sa.String(128), nullable=False),
    sa.Column("shading", sa.String(128), nullable=False),
    sa.Column("left_config", sa.String(128), nullable=False),
    sa.Column("right_config", sa.String(128), nullable=False),
    sa.Column("left_image", sa.String(64), nullable=False),
    sa.Column("right_image", sa.String(64), nullable=False),
    sa.Column("target_side", sa.String(8), nullable=False),
    sa.Column("correct_answer", sa.String(16), nullable=False),
    sa.Column("served_at", sa.DateTime(timezone=True), nullable=True),
    sa.UniqueConstraint("session_id", "idx", name="one_trial_per_position"),
)

answers = sa.Table(
    "answers", metadata,
    sa.Column("trial_id", sa.String(32), sa.ForeignKey("trials.id"), primary_key=True),
    sa.Column("session_id", sa.String(32), sa.ForeignKey("sessions.id"), nullable=False,
              index=True),
    sa.Column("answer", sa.String(16), nullable=False),
    sa.Column("correct", sa.Boolean, nullable=False),
    sa.Column("rt_ms", sa.Float, nullable=False),
    sa.Column("served_at", sa.DateTime(timezone=True), nullable=False),
    sa.Column("answered_at", sa.DateTime(timezone=True), nullable=False),
)

DB_FILE = "study.sqlite"


def now() -> dt.datetime:
    """The server's time, UTC, microseconds."""
    return dt.datetime.now(dt.timezone.utc)


def token_hash(token: str) -> str:
    """SHA-256 hex of a session token (the database stores only this)."""
    return hashlib.sha256(token.encode()).hexdigest()


def default_url(study_dir: str | Path) -> str:
    """The SQLite URL of a study directory's database."""
    return f"sqlite:///{(Path(study_dir) / DB_FILE).resolve()}"


def connect(url: str) -> sa.Engine:
    """An engine for ``url`` with the schema created; SQLite gets WAL, synchronous=FULL
    (a committed answer survives a crash of the process or the machine) and a 30 s busy
    timeout, so that concurrent writers wait instead of failing."""
    if url.startswith("sqlite"):
        eng = sa.create_engine(url, connect_args={"timeout": 30, "check_same_thread": False},
                               pool_size=8, max_overflow=32)

        @sa.event.listens_for(eng, "connect")
        def _pragmas(conn, _rec):  # noqa: ANN001 - DB-API connection
            cur = conn.cursor()
            cur.execute("PRAGMA journal_mode=WAL")
            cur.execute("PRAGMA synchronous=FULL")
            cur.execute("PRAGMA foreign_keys=ON")
            cur.close()
    else:
        eng = sa.create_engine(url, pool_size=8, max_overflow=32, pool_pre_ping=True)
    metadata.create_all(eng)
    return eng


def _iso(v: Any) -> Any:
    if isinstance(v, dt.datetime):
        if v.tzinfo is None:  # SQLite returns naive datetimes: they were stored as UTC
            v = v.replace(tzinfo=dt.timezone.utc)
        return v.isoformat()
    return v


EXPORT_COLUMNS = ("session", "participant_id", "experiment", "trial_id", "trial_index", "kind",
                  "pair", "view", "light", "shading", "left_config", "right_config",
                  "target_side", "answer", "correct", "rt_ms", "served_at", "answered_at")


def export_rows(eng: sa.Engine) -> list[dict[str, Any]]:
    """Every answer, one dict per row (long format, :data:`EXPORT_COLUMNS`), ordered by
    session and trial position."""
    q = (sa.select(sessions.c.id.label("session"), sessions.c.participant_id,
                   sessions.c.experiment, trials.c.id.label("trial_id"),
                   trials.c.idx.label("trial_index"), trials.c.kind, trials.c.pair,
                   trials.c.view, trials.c.light, trials.c.shading, trials.c.left_config,
                   trials.c.right_config, trials.c.target_side, answers.c.answer,
                   answers.c.correct, answers.c.rt_ms, answers.c.served_at,
                   answers.c.answered_at)
         .select_from(answers.join(trials, answers.c.trial_id == trials.c.id)
                      .join(sessions, answers.c.session_id == sessions.c.id))
         .order_by(sessions.c.created_at, sessions.c.id, trials.c.idx))
    with eng.connect() as c:
        return [{k: _iso(v) for k, v in r._mapping.items()} for r in c.execute(q)]


def status(eng: sa.Engine) -> dict[str, Any]:
    """Counts per experiment: sessions, consented, completed, answers."""
    out: dict[str, Any] = {}
    with eng.connect() as c:
        for e, n, nc, nd in c.execute(
                sa.select(sessions.c.experiment, sa.func.count(),
                          sa.func.count(sessions.c.consent_at),
                          sa.func.count(sessions.c.completed_at))
                .group_by(sessions.c.experiment)):
            out[e] = {"sessions": n, "consented": nc, "completed": nd, "answers": 0}
        for e, n in c.execute(sa.select(sessions.c.experiment, sa.func.count())
                              .select_from(answers.join(sessions))
                              .group_by(sessions.c.experiment)):
            out[e]["answers"] = n
    return out
