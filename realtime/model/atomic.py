"""Writing files safely: all or nothing, never half a file. The one writer of every save
(rigs, takes) and every export.

Every writer writes into temporary files beside its targets and renames them into place
only when everything was written. A target whose folder is missing, or that is a
read-only file, fails before any work with a message naming the path and the fix.
Read-only is judged by the file's permission bits as well as by ``os.access``: a
superuser may write anything, but a file marked read-only was marked so by someone.
"""

from __future__ import annotations

import os
import shutil
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from realtime.errors import FileFormatError


def check_target(path: str | Path, *, folder: bool = False) -> Path:
    """Fail clearly when ``path`` cannot be written; return it as a :class:`Path`."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise FileFormatError(
            path, None, f"folder {parent} does not exist; create it first or choose another path"
        )
    if folder:
        if path.exists() and not path.is_dir():
            raise FileFormatError(path, None, "is a file; a folder is expected here")
        if path.is_dir() and not _writable(path):
            raise FileFormatError(path, None, "folder is read-only; nothing was written")
    elif path.is_dir():
        raise FileFormatError(path, None, "is a folder; give a file name")
    elif path.exists() and not _writable(path):
        raise FileFormatError(
            path, None, "file is read-only; nothing was written (make it writable or choose "
            "another path)",
        )
    if not os.access(parent, os.W_OK | os.X_OK):
        raise FileFormatError(path, None, f"folder {parent} is not writable; nothing was written")
    return path


def _writable(path: Path) -> bool:
    mode = path.stat().st_mode
    return bool(mode & (stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH)) and os.access(path, os.W_OK)


def temp_beside(path: Path) -> Path:
    """A fresh temporary file name in ``path``'s folder that keeps its extension."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}",
                               dir=path.parent)
    os.close(fd)
    return Path(tmp)


@contextmanager
def atomic_files(*targets: str | Path) -> Iterator[list[Path]]:
    """Yield temporary paths for ``targets``; on success rename them all into place.

    On any error the temporaries are removed and the targets are left as they were.
    The targets are renamed in the order given (put the file that names the others last).
    """
    paths = [check_target(t) for t in targets]
    temps: list[Path] = []
    try:
        temps = [temp_beside(p) for p in paths]
        yield temps
        for target in paths:  # checked again: the file may have changed meanwhile
            check_target(target)
        for tmp, target in zip(temps, paths, strict=True):
            _finish(tmp, target)
            os.replace(tmp, target)
    finally:
        for tmp in temps:
            tmp.unlink(missing_ok=True)


def write_atomic(path: str | Path, data: str | bytes) -> None:
    """Write one file (text as UTF-8) so that readers see the old content or the new, never
    half of it; the new file keeps the old one's permissions."""
    with atomic_files(path) as (tmp,):
        tmp.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)


@contextmanager
def atomic_folder(target: str | Path) -> Iterator[Path]:
    """Yield a temporary folder beside ``target``; on success move its files into place.

    A missing ``target`` is created by one rename of the whole folder. Into an existing
    one, each file replaces its old version; files of earlier exports that this export
    does not write are left alone. Read-only files in the way fail before any is moved.
    """
    path = check_target(target, folder=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        yield tmp
        files = sorted(p for p in tmp.rglob("*") if p.is_file())
        if not path.exists():
            for f in files:
                _finish(f, None)
            for folder in [tmp, *(p for p in tmp.rglob("*") if p.is_dir())]:
                folder.chmod(0o777 & ~_umask())
            os.replace(tmp, path)
            return
        check_target(path, folder=True)
        for f in files:
            dest = path / f.relative_to(tmp)
            if dest.is_dir():
                raise FileFormatError(dest, None, "is a folder where an export file belongs")
            if dest.exists() and not _writable(dest):
                raise FileFormatError(dest, None, "file is read-only; nothing was written")
        for f in files:
            dest = path / f.relative_to(tmp)
            dest.parent.mkdir(parents=True, exist_ok=True)
            _finish(f, dest)
            os.replace(f, dest)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _finish(tmp: Path, target: Path | None) -> None:
    """Flush ``tmp`` to disk and give it the target's permissions (or the usual ones)."""
    if target is not None and target.exists():
        tmp.chmod(stat.S_IMODE(target.stat().st_mode))
    else:
        tmp.chmod(0o666 & ~_umask())
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
