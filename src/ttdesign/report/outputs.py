"""Output safety: ttdesign writes only where it may, and never loses a file it did not write.

- Every folder ttdesign writes holds a marker (:data:`MARKER`) listing the files it wrote.
  A folder is written only if it does not exist, is empty, or is marked and holds nothing but
  the files its marker lists; anything else (a user's folder, a regular file) is refused
  before any computation starts (:func:`check_output_folder`, :class:`OutputError`).
- A single output file (``--svg``, ``--write``) replaces only a file that carries ttdesign's
  mark in its first bytes (:func:`check_output_file`).
- Files are written under a temporary name in the same folder and renamed
  (:func:`atomic_write`); a whole folder is assembled in a temporary folder beside (a new
  folder) or inside (an existing one) its final place, and committed by renames with Ctrl-C
  held back for those few milliseconds (:func:`deferred_interrupts`). No temporary survives a
  failure or an interrupt.
- :func:`note_interrupt` / :func:`interrupt_requested`: an interrupt is remembered, so that one
  swallowed by a library still stops the command before it commits its output.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import shutil
import signal
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = [
    "CACHE_MARKER",
    "MARKER",
    "OutputError",
    "atomic_write",
    "check_cache_folder",
    "check_output_file",
    "check_output_folder",
    "check_writable",
    "clear_interrupt",
    "deferred_interrupts",
    "interrupt_requested",
    "mark_cache_folder",
    "note_interrupt",
    "output_folder",
]

#: The marker file of an output folder ttdesign wrote: JSON with the names of its files.
MARKER = ".ttdesign-output.json"
#: The marker file of a result cache folder.
CACHE_MARKER = ".ttdesign-cache.json"
#: Cache entries written before caches were marked: ``<section>-<hex>.pkl`` (and their index).
_OLD_CACHE_ENTRY = re.compile(r"^[a-z0-9_]+-[0-9a-f]{16,64}(\.pkl|\.keys\.json)$")
#: Temporary folder inside an existing output folder while it is being replaced.
_INPLACE_PREFIX = ".ttdesign-tmp."

_interrupted = False


class OutputError(ValueError):
    """An output path ttdesign must not or cannot write; the message names it and what to do."""


# -- interrupts --------------------------------------------------------------------------------


def note_interrupt() -> None:
    """Remember that the user asked to stop (called by the command line's SIGINT handler)."""
    global _interrupted
    _interrupted = True


def clear_interrupt() -> None:
    """Forget a noted interrupt (a command line starts, or has reported it)."""
    global _interrupted
    _interrupted = False


def interrupt_requested() -> bool:
    """Whether an interrupt was noted (even if some library swallowed its KeyboardInterrupt)."""
    return _interrupted


def _raise_if_interrupted() -> None:
    if _interrupted:
        raise KeyboardInterrupt


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[None]:
    """Hold SIGINT back while the block runs (a commit of renames, a cleanup), then deliver it.

    Only the main thread receives signals; elsewhere this does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: received.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if received:
            if callable(previous):
                previous(signal.SIGINT, None)
            elif previous != signal.SIG_IGN:
                raise KeyboardInterrupt


# -- checks before the work --------------------------------------------------------------------


def _shown(path: Path) -> str:
    return str(path) if str(path) else "''"


def _nearest_existing(path: Path) -> Path:
    current = path
    while not current.exists() and not current.is_symlink():
        if current.parent == current:
            break
        current = current.parent
    return current


def _check_writable_folder(folder: Path, flag: str, target: Path) -> None:
    """``folder`` (an existing directory) accepts new files: probed by making one and removing it."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".ttdesign-probe.", dir=folder)
    except OSError as exc:
        raise OutputError(
            f"{flag} {_shown(target)}: cannot write in {folder} ({exc.strerror or exc});"
            " give a path in a writable folder"
        ) from None
    os.close(fd)
    os.unlink(probe)


def _check_parent(path: Path, flag: str) -> None:
    """The nearest existing ancestor of ``path`` is a folder ttdesign can write in."""
    ancestor = _nearest_existing(path.parent)
    if not ancestor.is_dir():
        raise OutputError(f"{flag} {_shown(path)}: {ancestor} is a file, not a folder; give another path")
    _check_writable_folder(ancestor, flag, path)


def _resolved(path: str | Path, flag: str) -> Path:
    if not str(path).strip():
        raise OutputError(f"{flag}: empty path; give a file or folder name")
    return Path(os.path.abspath(os.path.expanduser(str(path))))


def _digest(path: Path) -> dict[str, Any]:
    """What the marker records of a file ttdesign wrote: its size and SHA-256."""
    h = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            h.update(block)
    return {"size": path.stat().st_size, "sha256": h.hexdigest()}


def _listed(folder: Path) -> dict[str, dict[str, Any]] | None:
    """The files ``folder``'s marker lists, with their recorded size and hash; None if it has
    no readable marker of this form (a marker of an older ttdesign lists names only: it proves
    nothing, so none of its files counts as ours)."""
    try:
        data = json.loads((folder / MARKER).read_text())
    except (OSError, ValueError):
        return None
    files = data.get("files") if isinstance(data, dict) else None
    if data.get("written_by") != "ttdesign" or not isinstance(files, dict):
        return None
    return {
        name: entry
        for name, entry in files.items()
        if name and "/" not in name and name not in (".", "..") and isinstance(entry, dict)
    }


def _ours(folder: Path, name: str, entry: dict[str, Any]) -> bool:
    """Whether ``folder/name`` is still the file ttdesign wrote there: a regular file of the
    recorded size and hash (a copied marker, or a file changed since, does not pass)."""
    path = folder / name
    records = entry.get("either", [entry])  # during a commit in place: the old or the new file
    try:
        if path.is_symlink() or not path.is_file():
            return False
        size = path.stat().st_size
        if not any(isinstance(r, dict) and r.get("size") == size for r in records):
            return False
        digest = _digest(path)
        return any(isinstance(r, dict) and r.get("sha256") == digest["sha256"] for r in records)
    except OSError:
        return False


def _manifest(folder: Path) -> dict[str, dict[str, Any]] | None:
    """The files of ``folder`` that ttdesign wrote and that are unchanged since (name ->
    size and hash), or None if it has no readable marker."""
    listed = _listed(folder)
    if listed is None:
        return None
    return {name: entry for name, entry in listed.items() if _ours(folder, name, entry)}


def _foreign_entries(folder: Path) -> list[str]:
    """Entries of ``folder`` that ttdesign did not write, or that changed since it did
    (everything, if it is not marked)."""
    ours = _manifest(folder)
    entries = sorted(os.listdir(folder))
    if ours is None:
        return entries
    return [e for e in entries if e != MARKER and e not in ours]


def check_output_folder(path: str | Path, flag: str = "--out") -> Path:
    """Check, before any work, that ``path`` may receive an output folder; return it absolute.

    Allowed: a new path in a writable folder, an empty folder, or a folder ttdesign marked that
    holds only the files it wrote. Refused with :class:`OutputError` (one line naming the path
    and what to do): a path that is a file, a folder holding anything ttdesign did not write,
    a place that cannot be written."""
    target = _resolved(path, flag)
    if target.is_symlink() and not target.exists():
        raise OutputError(f"{flag} {path}: a broken symbolic link; remove it or give another folder")
    if target.exists() and not target.is_dir():
        raise OutputError(
            f"{flag} {path}: is a file, not a folder; give a new folder name (ttdesign does not replace it)"
        )
    if target.is_dir():
        foreign = _foreign_entries(target)
        if foreign:
            shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
            raise OutputError(
                f"{flag} {path}: folder holds files ttdesign did not write ({shown}); give a new or empty folder"
                " (ttdesign never deletes them)"
            )
        _check_writable_folder(target, flag, target)
    else:
        _check_parent(target, flag)
    return target


def check_writable(path: str | Path, flag: str) -> Path:
    """Check, before any work, that ttdesign can write at ``path`` (an existing folder, or a
    new path in a writable folder), whatever else decides whether it may; return it absolute.
    A place that cannot be written is one :class:`OutputError` naming ``flag``."""
    target = _resolved(path, flag)
    if target.is_dir():
        _check_writable_folder(target, flag, target)
    else:
        _check_parent(target, flag)
    return target


def check_output_file(path: str | Path, flag: str, mark: bytes) -> Path:
    """Check, before any work, that file ``path`` may be written; return it absolute.

    An existing file is replaced only if its first kilobyte holds ``mark`` (ttdesign wrote it)."""
    target = _resolved(path, flag)
    if target.is_dir():
        raise OutputError(f"{flag} {path}: is a folder; give a file name")
    if target.exists():
        try:
            with open(target, "rb") as handle:
                head = handle.read(1024)
        except OSError as exc:
            reason = exc.strerror or exc
            raise OutputError(f"{flag} {path}: cannot be read ({reason}); give another file name") from None
        if mark not in head:
            raise OutputError(
                f"{flag} {path}: exists and was not written by ttdesign; give a new file name (ttdesign does not"
                " replace it)"
            )
    _check_parent(target, flag)
    return target


def check_cache_folder(path: str | Path, flag: str = "--cache") -> Path:
    """Check, before any work, that ``path`` may hold ttdesign's result cache; return it absolute.

    A new folder, an empty one, or one ttdesign marked as its cache (or that holds only cache
    entries of an earlier version)."""
    target = _resolved(path, flag)
    if target.exists() and not target.is_dir():
        raise OutputError(f"{flag} {path}: is a file, not a folder; give another cache folder or --no-cache")
    if target.is_dir():
        entries = os.listdir(target)
        if CACHE_MARKER not in entries:
            foreign = sorted(e for e in entries if not _OLD_CACHE_ENTRY.match(e))
            if foreign:
                raise OutputError(
                    f"{flag} {path}: folder holds files that are not ttdesign's cache ({', '.join(foreign[:3])});"
                    " give another cache folder or --no-cache"
                )
        _check_writable_folder(target, flag, target)
    else:
        _check_parent(target, flag)
    return target


def mark_cache_folder(folder: Path) -> None:
    """Create the cache folder if needed and mark it as ttdesign's cache."""
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / CACHE_MARKER).exists():
        atomic_write(folder / CACHE_MARKER, json.dumps({"written_by": "ttdesign", "kind": "cache"}) + "\n")


# -- writing -----------------------------------------------------------------------------------


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _make_parents(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; return those created, deepest first."""
    created = []
    current = folder
    while not current.exists():
        created.append(current)
        current = current.parent
    folder.mkdir(parents=True, exist_ok=True)
    return created


def _remove_empty(folders: list[Path]) -> None:
    for folder in folders:
        with contextlib.suppress(OSError):
            folder.rmdir()


def atomic_write(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    Ctrl-C is held back while the file is written, so that no temporary file is left."""
    path = Path(path)
    with deferred_interrupts():
        created = _make_parents(path.parent)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as handle:
                handle.write(data.encode() if isinstance(data, str) else data)
            os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual mode
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            _remove_empty(created)
            raise
    return path


def _write_marker(folder: Path, files: dict[str, dict[str, Any]]) -> None:
    """The marker of ``folder``: the files ttdesign wrote there, each with its size and hash."""
    data = {"written_by": "ttdesign", "kind": "output", "files": dict(sorted(files.items()))}
    atomic_write(folder / MARKER, json.dumps(data, indent=1) + "\n")


def _new_files(tmp: Path) -> list[str]:
    names = sorted(e for e in os.listdir(tmp) if e != MARKER)
    folders = [e for e in names if not (tmp / e).is_file()]
    if folders:
        raise AssertionError(f"an output folder holds files only, got {folders}")
    return names


@contextlib.contextmanager
def output_folder(path: str | Path, flag: str = "--out") -> Iterator[Path]:
    """Yield a temporary folder to write into; on success it becomes ``path``, on any failure
    or interrupt it is removed and ``path`` is as it was.

    ``path`` is checked first (:func:`check_output_folder`). A new folder is assembled beside
    its place and renamed; an existing one (empty, or ttdesign's own) is filled through a
    temporary folder inside it: the new files are renamed into place, the files of the earlier
    run that the new one does not have are removed, and the marker lists the new files."""
    target = check_output_folder(path, flag)
    existing = target.is_dir()
    created = [] if existing else _make_parents(target.parent)
    if existing:
        tmp = Path(tempfile.mkdtemp(prefix=_INPLACE_PREFIX, dir=target))
    else:
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp.", dir=target.parent))
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
        _raise_if_interrupted()
        with deferred_interrupts():
            names = _new_files(tmp)
            if existing:
                _commit_in_place(target, tmp, names, flag)
            else:
                _write_marker(tmp, {name: _digest(tmp / name) for name in names})
                try:
                    os.rename(tmp, target)
                except OSError as exc:
                    raise OutputError(f"{flag} {path}: appeared while ttdesign was writing it ({exc})") from None
    except BaseException:
        with deferred_interrupts():
            shutil.rmtree(tmp, ignore_errors=True)
            _remove_empty(created)
        raise


def _commit_in_place(target: Path, tmp: Path, names: list[str], flag: str) -> None:
    old = _manifest(target) or {}
    foreign = [e for e in _foreign_entries(target) if e != tmp.name]
    if foreign:
        raise OutputError(f"{flag} {target}: {foreign[0]} appeared while ttdesign was writing; nothing replaced")
    new = {name: _digest(tmp / name) for name in names}
    # The marker covers every file of ours in the folder at each step, the old and the new; a
    # name in both holds either content until its rename.
    during = {**old, **new}
    for name in set(old) & set(new):
        during[name] = {"either": [old[name], new[name]]}
    _write_marker(target, during)
    for name in names:
        os.replace(tmp / name, target / name)
    for name in sorted(set(old) - set(names)):
        with contextlib.suppress(FileNotFoundError):
            (target / name).unlink()
    _write_marker(target, new)
    tmp.rmdir()
