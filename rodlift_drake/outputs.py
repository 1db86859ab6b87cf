"""Writing a command's outputs so that nothing is lost: a set of files appears whole
or not at all, and nothing rodlift did not write is ever deleted or overwritten.

- ``output_directory(out)``: the files are written into a fresh hidden folder
  beside ``out`` and moved in with one rename when the block ends without error.
  On any error the staging folder is removed and an existing ``out`` is left
  exactly as it was. An existing ``out`` is replaced only if it is empty or holds
  nothing but the files of an earlier rodlift output set (recorded in its
  manifest ``.rodlift-output.json``); otherwise the command is refused before
  any work, naming the foreign files.
- ``output_file(out, suffixes)``: one file, written beside ``out`` and renamed
  into place; an existing regular file of that name is replaced (the user named
  it), an existing folder is refused.

``check_output_directory`` / ``check_output_file`` run the same checks up front,
so that a command refuses a bad ``--out`` before it spends time computing.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from rodlift_drake.errors import OutputPathError

MANIFEST = ".rodlift-output.json"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _file_mode() -> int:
    return 0o666 & ~_umask()


def _files_below(folder: Path) -> list[str]:
    return sorted(
        p.relative_to(folder).as_posix()
        for p in folder.rglob("*")
        if not p.is_dir() and p.name != MANIFEST
    )


def _recorded_files(folder: Path) -> set[str]:
    manifest = folder / MANIFEST
    if not manifest.is_file():
        return set()
    try:
        data = json.loads(manifest.read_text())
        return {str(f) for f in data["files"]}
    except (OSError, ValueError, KeyError, TypeError):
        return set()


def _writable_ancestor(path: Path) -> Path:
    """The nearest existing ancestor of ``path`` (the folder a new entry goes into)."""
    probe = path.absolute().parent
    while not probe.exists():
        probe = probe.parent
    return probe


def _check_parent(out: Path, what: str) -> None:
    ancestor = _writable_ancestor(out)
    if not ancestor.is_dir():
        raise OutputPathError(f"{what} {out}: {ancestor} is not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputPathError(f"{what} {out}: no permission to write in {ancestor}")


def check_output_directory(out: str | Path, what: str = "--out") -> Path:
    """Refuse an output folder that cannot be written or replaced safely."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputPathError(f"{what} {out} is an existing file; give a folder")
    _check_parent(out, what)
    if out.is_dir():
        if not os.access(out, os.W_OK | os.X_OK):
            raise OutputPathError(f"{what} {out}: no permission to write in it")
        foreign = [f for f in _files_below(out) if f not in _recorded_files(out)]
        if foreign:
            shown = ", ".join(foreign[:3]) + (" ..." if len(foreign) > 3 else "")
            raise OutputPathError(
                f"{what} {out} exists and holds {len(foreign)} file(s) rodlift did not write "
                f"({shown}); choose a new or empty folder, or move them away"
            )
    return out


def _commit_directory(staging: Path, out: Path) -> None:
    if not out.exists():
        os.rename(staging, out)
        return
    check_output_directory(out)  # again: something may have appeared meanwhile
    old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
    os.rmdir(old)
    os.rename(out, old)
    try:
        os.rename(staging, out)
    except OSError:
        os.rename(old, out)
        raise
    shutil.rmtree(old, ignore_errors=True)


@contextmanager
def output_directory(out: str | Path, what: str = "--out") -> Iterator[Path]:
    """Yield a staging folder; on success it becomes ``out`` (see the module doc)."""
    out = check_output_directory(out, what)
    out.absolute().parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    os.chmod(staging, 0o777 & ~_umask())  # mkdtemp makes it private; an output folder is not
    try:
        yield staging
        files = _files_below(staging)
        (staging / MANIFEST).write_text(
            json.dumps({"written_by": "rodlift", "files": files}, indent=1) + "\n"
        )
        _commit_directory(staging, out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def check_output_file(
    out: str | Path, suffixes: Iterable[str] | None = None, what: str = "--out"
) -> Path:
    """Refuse an output file path that is a folder, unwritable or of the wrong kind."""
    out = Path(out)
    if out.is_dir():
        raise OutputPathError(f"{what} {out} is an existing folder; give a file name")
    if suffixes is not None:
        allowed = tuple(suffixes)
        if out.suffix.lower() not in allowed:
            raise OutputPathError(
                f"{what} {out}: unsupported file type {out.suffix or '(none)'!r}; "
                f"use one of {', '.join(allowed)}"
            )
    if out.exists() and not out.is_file():
        raise OutputPathError(f"{what} {out} exists and is not a regular file")
    _check_parent(out, what)
    if out.exists() and not os.access(out, os.W_OK):
        raise OutputPathError(f"{what} {out}: no permission to replace it")
    return out


@contextmanager
def output_file(
    out: str | Path, suffixes: Iterable[str] | None = None, what: str = "--out"
) -> Iterator[Path]:
    """Yield a temporary path beside ``out``; on success it is renamed to ``out``."""
    out = check_output_file(out, suffixes, what)
    out.absolute().parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, _file_mode())
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
