"""Output files made safely: every path of a command checked before anything exists, each file written atomically.

Every file goes to a temporary name in its own folder, then is renamed into place (docs/architecture.md,
docs/reliability.md). Every layer that writes a file writes it here.
"""

from __future__ import annotations

import contextlib
import glob
import io
import os
import re
import secrets
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path

from . import signals
from .errors import AmfcPinError

TEMPORARY_PREFIX = ".amfc-pin."  # every temporary file amfc-pin makes starts so, and nothing else of it does
_TEMPORARY = re.compile(
    re.escape(TEMPORARY_PREFIX) + r"(?P<pid>[1-9][0-9]{0,9})\.(?P<token>[0-9a-f]{16})\.(?P<name>.+)\.tmp"
)
_TEMPORARY_EXTRA = len(TEMPORARY_PREFIX) + 10 + 1 + 16 + 1 + len(".tmp")  # bytes a temporary adds to a name
NAME_MAX = 255  # bytes in one file name (Linux, macOS)


def temporary_name(name: str) -> str:
    """A new temporary name for report ``name``: ``.amfc-pin.PID.TOKEN.NAME.tmp`` (TOKEN: 16 random hex digits).

    Only amfc-pin makes names of this one pattern (:func:`is_temporary`); the process id tells a
    live writer from a killed one.
    """
    return f"{TEMPORARY_PREFIX}{os.getpid()}.{secrets.token_hex(8)}.{name}.tmp"


def is_temporary(file_name: str, name: str | None = None) -> int | None:
    """The writer's process id if ``file_name`` is an amfc-pin temporary (of report ``name``), else None.

    The whole name must match the pattern of :func:`temporary_name`: ``.o.csv.backup.tmp`` does not.
    """
    match = _TEMPORARY.fullmatch(file_name)
    if match is None or (name is not None and match["name"] != name):
        return None
    return int(match["pid"])


def _text(path: str | os.PathLike) -> str:
    return os.fsdecode(os.fspath(path))


_PROTECTED: list[tuple[str, str]] = []  # (label, path) of the running command's inputs: see protected()


@contextlib.contextmanager
def protected(inputs: Sequence[tuple[str, str | os.PathLike | None]]) -> Iterator[None]:
    """Within the block, every output path :func:`prepare_outputs` checks is also checked against ``inputs``.

    Every file amfc-pin writes passes there, so none may be one of the inputs, whatever its name,
    through links and ``.``.

    Args:
        inputs: (label, path) of each file the command reads, e.g. ``("--robot", "arm.urdf")``; None
            paths are skipped.
    """
    added = [(label, _text(path)) for label, path in inputs if path is not None]
    _PROTECTED.extend(added)
    try:
        yield
    finally:
        del _PROTECTED[len(_PROTECTED) - len(added) :]


def _absolute(text: str, label: str) -> str:
    """``text`` made absolute; a relative path once the current folder was deleted is refused."""
    if os.path.isabs(text):
        return text
    try:
        return os.path.join(os.getcwd(), text)
    except FileNotFoundError:
        raise AmfcPinError(
            f"{label} {text!r} is relative, but the current folder no longer exists;"
            " cd to an existing folder or give an absolute path"
        ) from None


def _nearest_existing(folder: str) -> str:
    """``folder`` or its nearest ancestor that exists (lexically: ``a/b/..`` is looked at as written)."""
    current = os.path.normpath(_absolute(folder, "folder"))
    while not os.path.lexists(current):
        parent = os.path.dirname(current)
        if parent == current:
            break
        current = parent
    return current


def _check_output(label: str, raw: str | os.PathLike) -> Path:
    """Every check of one output path that touches nothing: name, type, folder in the way."""
    text = _text(raw)
    if not text:
        raise AmfcPinError(f"{label} is empty; give a file name")
    _absolute(text, label)
    base = os.path.basename(text)
    if text.endswith(("/", os.sep)) or base in ("", ".", ".."):
        raise AmfcPinError(f"{label} {text!r} ends in '{base or '/'}', so it names a folder; give a file name")
    path = Path(text)
    if path.is_dir():
        raise AmfcPinError(f"{label} {text!r} is a folder; give a file name")
    if os.path.lexists(path) and (path.is_symlink() or not path.is_file()):
        raise AmfcPinError(
            f"{label} {text!r} exists and is not a regular file (a link or a device);"
            " give a new file name or a regular file to replace"
        )
    if os.path.lexists(path) and not os.access(path, os.W_OK):
        raise AmfcPinError(
            f"{label} {text!r} exists and cannot be opened for writing (read-only, or another user's);"
            " amfc-pin does not replace it: give another name, or make it writable"
        )
    if len(os.fsencode(base)) + _TEMPORARY_EXTRA > NAME_MAX:
        raise AmfcPinError(f"{label} {text!r}: the file name is too long; give a name of at most 200 bytes")
    folder = os.path.dirname(text) or "."
    existing = _nearest_existing(folder)
    if not os.path.isdir(existing):
        raise AmfcPinError(
            f"cannot create folder {folder!r} for {base!r}: a file is in the way ({existing!r}); give a writable folder"
        )
    return path


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """``a`` and ``b`` are one file: the same path once links and ``..`` are resolved, or the same inode."""
    a, b = _absolute(_text(a), "path"), _absolute(_text(b), "path")
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist yet
        return False


def prepare_outputs(
    outputs: Sequence[tuple[str, str | os.PathLike | None]],
    inputs: Sequence[tuple[str, str | os.PathLike | None]] = (),
    create: bool = True,
) -> list[Path | None]:
    """Check every output path of a command, then create their folders; returns them as paths.

    Every check runs before anything is created, folders included, so a refused command leaves
    the disk as it was. Refused: an output that names an input or another output (through links
    and ``..``); a name ending in ``/`` (a folder); an existing folder, link or device; an existing
    file the user could not open for writing (``os.access``: the rename would replace it all the
    same); a relative path once the current folder was deleted; a folder that cannot be created
    or written. Then the folders are made (and removed again if one
    cannot be), and what killed runs left of these reports is removed
    (:func:`remove_stale_temporaries`).

    Args:
        outputs: (label, path) of each file the command writes, e.g. ``("--csv", "run.csv")``;
            a None path is skipped.
        inputs: (label, path) of each file the command reads, e.g. ``("--urdf", "arm.urdf")``;
            the inputs declared with :func:`protected` are checked too.
        create: False to check only: no folder is made and no temporary removed.

    Raises:
        AmfcPinError: naming the option and the path, and what is accepted.
    """
    given = [(label, _text(path)) for label, path in outputs if path is not None]
    paths = [_check_output(label, path) for label, path in given]
    read = [(label, _text(path)) for label, path in inputs if path is not None] + _PROTECTED
    for i, (label, path) in enumerate(given):
        for in_label, in_path in read:
            if same_file(path, in_path):
                raise AmfcPinError(
                    f"{label} {path!r} is the input {in_label} {in_path!r}; amfc-pin never writes over its inputs:"
                    " give another output name"
                )
        for other_label, other in given[:i]:
            if same_file(path, other):
                raise AmfcPinError(f"{other_label} and {label} name the same file {path!r}; give two names")
    folders = list(dict.fromkeys(path.parent for path in paths))
    for folder in folders:
        _probe(folder)
    if not create:
        it = iter(paths)
        return [None if path is None else next(it) for _, path in outputs]
    created: list[Path] = []
    try:
        for folder in folders:
            _make_folder(folder, created)
    except AmfcPinError:
        for made in reversed(created):
            with contextlib.suppress(OSError):
                made.rmdir()
        raise
    for path in paths:
        remove_stale_temporaries(path.parent, [path.name])
    it = iter(paths)
    return [None if path is None else next(it) for _, path in outputs]


def _probe(folder: Path) -> None:
    """Refuse a folder that cannot take files, by trying (root passes ``os.access`` even on /sys).

    A folder still to be made is judged by its nearest existing ancestor, where it would be made.
    The probe is an unnamed file (``O_TMPFILE`` on Linux): nothing appears in the folder.
    """
    existing = _nearest_existing(str(folder))
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as exc:
        if os.path.normpath(existing) == os.path.normpath(_absolute(str(folder), "folder")):
            raise AmfcPinError(
                f"cannot write to folder {str(folder)!r} ({exc.strerror}); give an output path in a writable folder"
            ) from None
        raise AmfcPinError(f"cannot create folder {str(folder)!r} in {existing!r}: {exc.strerror}") from None


def _make_folder(folder: Path, created: list[Path]) -> None:
    """``mkdir -p folder``, appending each folder it makes to ``created``."""
    missing = []
    current = folder
    while not os.path.lexists(current) and current != current.parent:
        missing.append(current)
        current = current.parent
    for path in reversed(missing):
        try:
            path.mkdir()
        except FileExistsError:  # made meanwhile by someone else
            if not path.is_dir():
                raise AmfcPinError(f"cannot create folder {str(folder)!r}: a file is in the way") from None
            continue
        except OSError as exc:
            raise AmfcPinError(f"cannot create folder {str(folder)!r}: {exc.strerror}") from None
        created.append(path)


def prepare_folder(path: str | Path) -> Path:
    """Check one output path and create its folder: :func:`prepare_outputs` for a single file.

    Raises:
        AmfcPinError: naming the folder, if it cannot be created or written, or naming ``path`` if it
            is a folder, a link or a device.
    """
    (prepared,) = prepare_outputs([("output path", path)])
    assert prepared is not None
    return prepared


def remove_stale_temporaries(folder: str | Path, names: Iterable[str]) -> None:
    """Delete the temporary files of reports ``names`` in ``folder`` whose writing process is gone.

    A run killed by SIGKILL cannot clean up after itself; the next run that writes the same report
    does. Only names of the one pattern of :func:`temporary_name` are looked at, so a user's
    ``.o.csv.backup.tmp`` is never touched; a temporary file of a process that is still running
    (another run writing the same report) is left alone.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return
    wanted = set(names)
    for stale in folder.glob(f"{glob.escape(TEMPORARY_PREFIX)}*.tmp"):
        match = _TEMPORARY.fullmatch(stale.name)
        if match is None or match["name"] not in wanted or _alive(int(match["pid"])):
            continue
        if stale.is_symlink() or not stale.is_file():
            continue
        with contextlib.suppress(OSError):
            stale.unlink()


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def atomic_write(path: str | Path, write: Callable[[io.BufferedWriter], None]) -> Path:
    """Call ``write`` on a temporary file beside ``path``, then rename it onto ``path``.

    The temporary file is created, written, flushed to disk and renamed with signals deferred
    (:func:`amfc_pin.signals.deferred`): a signal that arrived meanwhile, or earlier and was
    swallowed, stops the rename, the temporary is removed, and the signal's exception is raised.

    Raises:
        AmfcPinError: if the folder cannot be created or written, or the disk refuses the data.
    """
    path = prepare_folder(path)
    signals.check()  # a safe point: nothing is created after a signal
    tmp = path.parent / temporary_name(path.name)
    renamed = False
    with signals.deferred():
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o644)
            with os.fdopen(fd, "wb") as handle:
                write(handle)
                handle.flush()
                os.fsync(handle.fileno())
            if signals.arrived() is None:  # the last look before the rename
                os.replace(tmp, path)
                renamed = True
        except OSError as exc:
            raise AmfcPinError(
                f"cannot write {str(path)!r}: {exc.strerror or exc}; the previous file is untouched"
            ) from None
        finally:
            if not renamed:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
    return path
