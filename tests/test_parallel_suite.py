"""The suite on several cores (pytest-xdist, ``--dist loadgroup``): a file on one worker, each session study once."""

from __future__ import annotations

from pathlib import Path

import pytest

from amfc_pin.study.executor import available_cores

from conftest import SESSION_STUDIES, pytest_xdist_auto_num_workers

TESTS = Path(__file__).parent


class _Collected:
    items: list[pytest.Item]

    def pytest_collection_finish(self, session: pytest.Session) -> None:
        self.items = list(session.items)


@pytest.fixture(scope="module")
def suite() -> list[pytest.Item]:
    """Every test of the suite, as its collection marked it (collected again, in this process)."""
    collected = _Collected()
    code = pytest.main([str(TESTS), "--collect-only", "-q", "-n", "0", "-p", "no:cacheprovider"], plugins=[collected])
    assert code == 0
    return collected.items


def _group(item: pytest.Item) -> str:
    marks = [mark.args[0] for mark in item.iter_markers("xdist_group")]
    assert len(marks) == 1, f"{item.nodeid}: xdist groups {marks}"
    return marks[0]


def test_every_test_of_a_session_study_is_in_that_studys_one_group(suite: list[pytest.Item]) -> None:
    for study in SESSION_STUDIES:
        readers = [item for item in suite if study in item.fixturenames]
        assert readers, f"no test reads the session study {study!r}"
        assert len({_group(item) for item in readers}) == 1, study


def test_every_test_of_a_file_is_in_one_group(suite: list[pytest.Item]) -> None:
    by_file: dict[str, set[str]] = {}
    for item in suite:
        by_file.setdefault(item.nodeid.split("::", 1)[0], set()).add(_group(item))
    assert all(len(groups) == 1 for groups in by_file.values()), {f: g for f, g in by_file.items() if len(g) > 1}
    plain = [f for f, groups in by_file.items() if not next(iter(groups)).startswith("study-")]
    assert plain and all(by_file[f] == {f} for f in plain)  # a file that reads no study is a group of its own


def test_the_default_run_spreads_the_suite_over_the_cores(pytestconfig: pytest.Config) -> None:
    assert pytest_xdist_auto_num_workers(pytestconfig) == available_cores()  # the cores it may run on, no more
    addopts = pytestconfig.getini("addopts")
    assert "-n" in addopts and addopts[addopts.index("-n") + 1] == "auto"
    assert "--dist" in addopts and addopts[addopts.index("--dist") + 1] == "loadgroup"
