"""The design's linear algebra: scipy.linalg's own results, bit for bit, whether computed or read back from disk."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from amfc_pin.control import linalg


@pytest.fixture
def folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty cache folder of this test's, and no result kept in this process."""
    monkeypatch.setenv(linalg.CACHE_ENV, str(tmp_path / "kept"))
    monkeypatch.setattr(linalg, "_MEMORY", {})
    return tmp_path / "kept"


def _inputs(rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    """Seeded (A, Q) pairs: A stable (eigenvalues shifted left), Q symmetric positive definite; sizes 2, 6, 12."""
    out = []
    for n in (2, 6, 12):
        a = rng.normal(0.0, 1.0, (n, n))
        a -= (np.max(np.linalg.eigvals(a).real) + 1.0) * np.eye(n)
        m = rng.normal(0.0, 1.0, (n, n))
        out.append((a, m @ m.T + n * np.eye(n)))
    return out


def _no_scipy() -> None:
    raise AssertionError("scipy.linalg was asked for a result kept on disk")


def test_results_are_scipys_bits_computed_then_read_back(folder: Path, rng, monkeypatch) -> None:
    cases = _inputs(rng)
    for a, q in cases:
        np.testing.assert_array_equal(linalg.expm(0.1 * a), scipy.linalg.expm(0.1 * a), strict=True)
        # a transposed view, as the AMFC's Aᵀ: the same bits as scipy's own call on it
        np.testing.assert_array_equal(linalg.solve_continuous_lyapunov(a.T, -q),
                                      scipy.linalg.solve_continuous_lyapunov(a.T, -q), strict=True)  # fmt: skip
    assert len(list(folder.glob("*.npy"))) == 2 * len(cases)
    monkeypatch.setattr(linalg, "_MEMORY", {})  # as a new process: only the disk holds them
    monkeypatch.setattr(linalg, "_scipy", _no_scipy)
    for a, q in cases:
        np.testing.assert_array_equal(linalg.expm(0.1 * a), scipy.linalg.expm(0.1 * a), strict=True)
        np.testing.assert_array_equal(linalg.solve_continuous_lyapunov(a.T, -q),
                                      scipy.linalg.solve_continuous_lyapunov(a.T, -q), strict=True)  # fmt: skip
    kept = linalg.expm(0.1 * cases[0][0])
    kept[:] = 0.0  # a caller's change reaches no later call
    np.testing.assert_array_equal(linalg.expm(0.1 * cases[0][0]), scipy.linalg.expm(0.1 * cases[0][0]))


def test_a_result_is_kept_for_its_numpy_scipy_and_cpu_only(folder: Path, rng, monkeypatch) -> None:
    a = _inputs(rng)[1][0]
    linalg.expm(a)
    monkeypatch.setattr(linalg, "_MEMORY", {})
    monkeypatch.setattr(linalg, "_stamp", lambda: b"numpy 9\nscipy 9\nanother cpu")
    monkeypatch.setattr(linalg, "_scipy", _no_scipy)
    with pytest.raises(AssertionError, match="was asked"):
        linalg.expm(a)


def test_the_real_stamp_names_numpy_scipy_and_the_cpu() -> None:
    import llvmlite.binding

    stamp = linalg._stamp().decode()
    assert np.__version__ in stamp and scipy.__version__ in stamp
    assert stamp.splitlines()[-1] == llvmlite.binding.get_host_cpu_name()


def test_a_damaged_or_foreign_entry_is_computed_again(folder: Path, rng, monkeypatch) -> None:
    a = _inputs(rng)[1][0]
    expected = scipy.linalg.expm(a)
    linalg.expm(a)
    (entry,) = folder.glob("*.npy")
    for damage in (b"", b"\x93NUMPY garbage", None):
        if damage is None:
            np.save(entry, np.zeros((2, 2)))  # a float64 array of another shape
        else:
            entry.write_bytes(damage)
        monkeypatch.setattr(linalg, "_MEMORY", {})
        np.testing.assert_array_equal(linalg.expm(a), expected, strict=True)
    assert [p.name for p in folder.iterdir()] == [entry.name]  # rewritten whole, no temporary left


def _entry(folder: Path, a: np.ndarray, monkeypatch) -> Path:
    """The file that keeps expm(a), written by a first call; nothing then kept in this process."""
    linalg.expm(a)
    (entry,) = folder.glob("*.npy")
    monkeypatch.setattr(linalg, "_MEMORY", {})
    return entry


def test_a_planted_entry_is_never_read(folder: Path, rng, monkeypatch, tmp_path: Path) -> None:
    """A link, a FIFO, another user's file, or any file in a folder others may write: computed again, never read."""
    a = _inputs(rng)[1][0]
    expected = scipy.linalg.expm(a)
    entry = _entry(folder, a, monkeypatch)
    elsewhere = tmp_path / "elsewhere.npy"
    entry.rename(elsewhere)
    entry.symlink_to(elsewhere)  # a link to a right answer: still not followed
    monkeypatch.setattr(linalg, "_scipy", _no_scipy)
    with pytest.raises(AssertionError, match="was asked"):
        linalg.expm(a)
    entry.unlink()
    os.mkfifo(entry)  # a FIFO would block a plain open
    with pytest.raises(AssertionError, match="was asked"):
        linalg.expm(a)
    entry.unlink()
    elsewhere.rename(entry)
    folder.chmod(0o777)  # a folder others may write: neither read nor written
    with pytest.raises(AssertionError, match="was asked"):
        linalg.expm(a)
    folder.chmod(0o700)
    np.testing.assert_array_equal(linalg.expm(a), expected, strict=True)  # the same file, read back
    if os.getuid() == 0:  # only root can give a file away
        monkeypatch.setattr(linalg, "_MEMORY", {})
        os.chown(entry, 65534, -1)
        with pytest.raises(AssertionError, match="was asked"):
            linalg.expm(a)


def test_where_nothing_can_be_written_each_result_is_computed(tmp_path: Path, rng, monkeypatch) -> None:
    a = _inputs(rng)[0][0]
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    for value in (str(blocker / "kept"), ""):  # a folder that cannot be made; none at all
        monkeypatch.setenv(linalg.CACHE_ENV, value)
        monkeypatch.setattr(linalg, "_MEMORY", {})
        np.testing.assert_array_equal(linalg.expm(a), scipy.linalg.expm(a), strict=True)
    assert linalg.cache_folder() is None
    assert blocker.read_text() == "not a folder"


def test_the_folder_is_the_users_cache_unless_named(monkeypatch) -> None:
    monkeypatch.delenv(linalg.CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", "/somewhere/cache")
    assert linalg.cache_folder() == Path("/somewhere/cache/amfc-pin")
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert linalg.cache_folder() == Path(os.path.expanduser("~")) / ".cache" / "amfc-pin"
    monkeypatch.setenv(linalg.CACHE_ENV, "/given")
    assert linalg.cache_folder() == Path("/given")


def test_past_the_bound_results_are_computed_not_kept(folder: Path, rng, monkeypatch) -> None:
    monkeypatch.setattr(linalg, "MAX_ENTRIES", 2)
    cases = _inputs(rng)
    for a, _ in cases:
        np.testing.assert_array_equal(linalg.expm(a), scipy.linalg.expm(a), strict=True)
    assert len(list(folder.iterdir())) == 2


@pytest.mark.parametrize("engine", ["pinocchio", "compiled"])
def test_a_run_whose_design_was_met_before_never_imports_scipy_linalg(tmp_path: Path, engine: str) -> None:
    """The first run computes the reference model's exponential and the AMFC's P; a later process reads them.

    The compiled loop's second process loads its kernels from numba's cache without readying numba's
    compiler, whose linear algebra would import scipy.linalg (numba.np.linalg).
    """
    code = ("import sys; from amfc_pin.study.result import run; from amfc_pin.study.spec import RunSpec;"
            f" r = run(RunSpec('amfc', 'step', 5.0, duration=0.05), engine={engine!r});"
            " print('scipy.linalg' in sys.modules, 'numba.np.linalg' in sys.modules, r.metrics()[0].max_error_deg,"
            " r.engine)")  # fmt: skip
    env = {**os.environ, linalg.CACHE_ENV: str(tmp_path / "kept")}
    first, second = (subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                                    timeout=300, check=True).stdout.split() for _ in range(2))  # fmt: skip
    assert first[0] == "True" and second[:2] == ["False", "False"]
    assert first[2:] == second[2:] and second[3] == engine  # the same run, to the digits printed
