"""The experiment server on PostgreSQL (through SQLAlchemy Core, the same code as SQLite):
the HTTP API tests of test_study_server, rerun against a throwaway cluster started by
tests/study_pg.py. Skipped, with the reason, where PostgreSQL cannot run here."""

from __future__ import annotations

import pytest

pytest.importorskip("sqlalchemy", reason="luxel[study] is not installed")

from .study_pg import Cluster, why_not  # noqa: E402

_why = why_not()
if _why:
    pytest.skip(f"PostgreSQL tests skipped: {_why}", allow_module_level=True)

from luxel.study.server import Study, StudyServer  # noqa: E402

from .study_helpers import fake_study  # noqa: E402
from .test_study_server import (  # noqa: E402,F401 - rerun here with this module's fixtures
    ADMIN, test_a_closed_tab_resumes_without_rerandomizing,
    test_a_participant_completes_main_and_the_export_holds_the_answers,
    test_every_bad_request_is_refused_and_stores_nothing,
    test_fifty_simultaneous_participants_lose_and_mix_nothing)

pytestmark = pytest.mark.timeout(300)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    with Cluster(tmp_path_factory.mktemp("pg") / "cluster") as c:
        yield c


@pytest.fixture()
def study_dir(tmp_path):
    return fake_study(tmp_path / "study", n_pairs=4, shadings=("LS", "AO", "DI"))


@pytest.fixture()
def server(study_dir, cluster):
    url = cluster.new_database()
    with StudyServer(Study(study_dir, url=url, admin_token=ADMIN)) as srv:
        assert srv.study.engine.dialect.name == "postgresql"
        yield srv
