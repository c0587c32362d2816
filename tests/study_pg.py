"""A throwaway PostgreSQL cluster for the study's database tests.

Uses the server binaries of Debian's ``postgresql`` package (``initdb``/``pg_ctl`` on the
PATH or under /usr/lib/postgresql/*/bin; ``.ci/run`` installs the package). The cluster
lives in a temporary directory, listens on 127.0.0.1 at a free port with ``trust``
authentication, and is stopped at the end. PostgreSQL refuses to run as root, so as root
the cluster runs as the ``postgres`` user (``runuser``). ``why_not()`` says why it cannot
run here, for the skip message.
"""

from __future__ import annotations

import glob
import os
import shutil
import socket
import subprocess
import time
import uuid
from pathlib import Path


def _bin(name: str) -> str | None:
    found = sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"))
    return found[-1] if found else shutil.which(name)


def why_not() -> str | None:
    """None when a cluster can be started here, else the reason."""
    for n in ("initdb", "pg_ctl"):
        if _bin(n) is None:
            return f"no {n} (apt-get install postgresql; .ci/run does it)"
    try:
        import psycopg  # noqa: F401
    except ImportError:
        return "psycopg is not installed (pip install -e '.[study]')"
    if os.geteuid() == 0:
        import pwd

        try:
            pwd.getpwnam("postgres")
        except KeyError:
            return "running as root and there is no 'postgres' user to run the server"
        if shutil.which("runuser") is None:
            return "running as root without runuser"
    return None


class Cluster:
    """``with Cluster(tmp) as pg: pg.new_database() -> SQLAlchemy URL``."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.data = self.root / "pgdata"
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        self.port = s.getsockname()[1]
        s.close()

    def _run(self, *cmd: str) -> None:
        pre = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
        r = subprocess.run(pre + list(cmd), capture_output=True, text=True, cwd="/")
        if r.returncode != 0:
            log = self.root / "log"
            tail = log.read_text()[-2000:] if log.exists() else ""
            raise RuntimeError(f"{' '.join(cmd)} failed ({r.returncode}): {r.stdout}{r.stderr}"
                               f"\n-- server log --\n{tail}")

    def __enter__(self) -> "Cluster":
        self.root.mkdir(parents=True, exist_ok=True)
        if os.geteuid() == 0:
            shutil.chown(self.root, "postgres")
            os.chmod(self.root, 0o755)
            for p in self.root.parents:  # the server must reach its data directory
                if str(p).startswith("/tmp/") and p != Path("/tmp"):
                    os.chmod(p, os.stat(p).st_mode | 0o011)
        self._run(_bin("initdb"), "-D", str(self.data), "-U", "postgres", "--auth=trust",
                  "-E", "UTF8", "--no-sync")
        self._run(_bin("pg_ctl"), "-D", str(self.data), "-l", str(self.root / "log"), "-w",
                  "-o", f"-p {self.port} -c listen_addresses=127.0.0.1 -k {self.root} "
                  "-c max_connections=200", "start")
        return self

    def url(self, db: str = "postgres") -> str:
        return f"postgresql+psycopg://postgres@127.0.0.1:{self.port}/{db}"

    def new_database(self) -> str:
        """Create an empty database; returns its SQLAlchemy URL."""
        import psycopg

        name = f"t_{uuid.uuid4().hex[:12]}"
        with psycopg.connect(f"host=127.0.0.1 port={self.port} user=postgres dbname=postgres",
                             autocommit=True) as c:
            c.execute(f"CREATE DATABASE {name}")
        return self.url(name)

    def __exit__(self, *exc: object) -> None:
        try:
            self._run(_bin("pg_ctl"), "-D", str(self.data), "-m", "immediate", "-w", "-t", "120",
                      "stop")
        except RuntimeError:
            if (self.data / "postmaster.pid").exists():  # still running: a real failure
                raise
        finally:
            time.sleep(0.1)
            shutil.rmtree(self.root, ignore_errors=True)
