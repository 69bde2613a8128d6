"""Writing files safely: all or nothing, never half a file. The one writer of every save
(rigs, takes) and every export.

Every writer writes into temporary files beside its targets and renames them into place
only when everything was written. A target whose folder is missing, or that is a
read-only file, fails before any work with a message naming the path and the fix.
Read-only is judged by the file's permission bits as well as by ``os.access``: a
superuser may write anything, but a file marked read-only was marked so by someone.
A target must be a plain file path (or folder): never a device, a FIFO or a socket
(renaming onto ``/dev/null`` as root would replace the device), never the root folder.
Multi-file outputs appear complete or not at all: a folder is swapped in whole
(:func:`atomic_folder`); temporaries left by a killed writer are removed by the next one.
"""

from __future__ import annotations

import ctypes
import errno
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
    path = check_path(path)
    parent = path.parent if str(path.parent) else Path(".")
    _refuse_special(path)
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
    if not os.access(parent, os.W_OK | os.X_OK) or not _writable(parent):
        raise FileFormatError(path, None, f"folder {parent} is not writable; nothing was written")
    return path


def check_folder(path: str | Path) -> Path:
    """A folder that files will be written into, created (with its parents) if missing.

    It fails clearly, before anything is created, when the folder (or, while it is missing,
    the nearest existing folder above it) is a file, a device or read-only, and turns an
    OS error while creating it (a full or read-only disk) into one line naming it.
    """
    path = check_path(path)
    existing = path
    while not existing.exists() and existing != existing.parent:
        if existing.is_symlink():  # a dangling link: mkdir would fail obscurely
            raise FileFormatError(existing, None, "is a link to nothing; give a folder")
        existing = existing.parent
    _refuse_special(existing)
    if not existing.is_dir():
        raise FileFormatError(existing, None, "is a file; a folder is expected here")
    if not _writable(existing) or not os.access(existing, os.W_OK | os.X_OK):
        raise FileFormatError(existing, None, "folder is read-only; nothing was written")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FileFormatError(path, None, f"cannot create the folder: {exc.strerror or exc}; "
                              "nothing was written") from None
    return path


def check_path(path: str | Path) -> Path:
    """``path`` as a :class:`Path` if the system can name it: no NUL byte, no component
    over 255 bytes, encodable; otherwise a clear error (never an OS traceback)."""
    text = os.fspath(path)
    if "\0" in text:
        raise FileFormatError(text.replace("\0", "\\0"), None, "path holds a NUL byte")
    try:
        parts = os.fsencode(text).split(b"/")
    except UnicodeEncodeError:
        raise FileFormatError(ascii(text), None, "path cannot be encoded") from None
    if any(len(part) > 255 for part in parts):
        raise FileFormatError(text[:80] + "...", None,
                              "a path component is longer than 255 bytes")
    return Path(text)


def _refuse_special(path: Path) -> None:
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        return
    except OSError as exc:  # a symlink loop, a name too long for the system
        raise FileFormatError(path, None, f"cannot use this path: {exc.strerror}") from None
    if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        raise FileFormatError(path, None, "is a device, FIFO or socket; give a regular file "
                              "or folder path (nothing was written)")
    if stat.S_ISDIR(mode) and path.resolve() == path.resolve().parent:
        raise FileFormatError(path, None, "is the root folder; give a folder of its own")


def safe_file_name(name: str, fallback: str = "unnamed") -> str:
    """``name`` (from user data: a track, a vehicle) as one plain file name: no separator,
    no control or reserved character, not ``.``/``..``, encodable, at most 200 bytes."""
    bad = '<>:"/\\|?*'
    out = "".join("_" if c in bad or ord(c) < 32 or 0xD800 <= ord(c) < 0xE000 else c
                  for c in name).strip(" .")
    out = out.encode("utf-8")[:200].decode("utf-8", "ignore").rstrip(" .")
    return out or fallback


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
    for p in paths:
        _remove_stale(p, f".{glob_escape(p.stem)}.{'?' * 8}.tmp{glob_escape(p.suffix)}")
    temps: list[Path] = []
    try:
        with _write_errors(paths[0]):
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


class WriteError(FileFormatError):
    """An OS error while writing (a full or read-only disk); ``reason`` is the system's
    words for it (``No space left on device``)."""

    def __init__(self, path: str | Path, reason: str) -> None:
        self.reason = reason
        super().__init__(path, None, f"cannot write: {reason}; nothing was written (the old "
                         "file, if any, is unchanged)")


@contextmanager
def _write_errors(path: Path) -> Iterator[None]:
    """An OS error while writing (a full or read-only disk) as one clear line."""
    try:
        yield
    except OSError as exc:
        raise WriteError(path, str(exc.strerror or exc)) from None


def write_atomic(path: str | Path, data: str | bytes) -> None:
    """Write one file (text as UTF-8) so that readers see the old content or the new, never
    half of it; the new file keeps the old one's permissions."""
    with atomic_files(path) as (tmp,):
        tmp.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)


@contextmanager
def atomic_folder(target: str | Path) -> Iterator[Path]:
    """Yield a temporary folder beside ``target``; on success swap it in whole.

    A missing ``target`` is created by one rename of the whole folder. An existing one is
    exchanged with the new folder in one step (Linux ``renameat2``; elsewhere two renames,
    the old folder kept aside until the new one is in place), so a reader or a kill sees
    the old export or the new one, never a mix. Files of earlier exports that this export
    does not write are carried over. Read-only files in the way fail before any is moved.
    Temporary folders left beside ``target`` by a killed export are removed first.
    """
    path = check_target(target, folder=True)
    _remove_stale(path, f".{glob_escape(path.name)}.{'?' * 8}.tmp")
    with _write_errors(path):
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        with _write_errors(path):
            yield tmp
            files = sorted(p for p in tmp.rglob("*") if p.is_file())
            if path.exists():
                check_target(path, folder=True)
                for f in files:
                    dest = path / f.relative_to(tmp)
                    if dest.is_dir():
                        raise FileFormatError(dest, None,
                                              "is a folder where an export file belongs")
                    if dest.exists() and not _writable(dest):
                        raise FileFormatError(dest, None, "file is read-only; nothing was written")
                _carry_over(path, tmp)
            for f in files:
                _finish(f, path / f.relative_to(tmp))
            mode = stat.S_IMODE(path.stat().st_mode) if path.exists() else 0o777 & ~_umask()
            for folder in [*(p for p in tmp.rglob("*") if p.is_dir()), tmp]:
                folder.chmod(mode)
            _fsync_dir(tmp)
            if not path.exists():
                os.replace(tmp, path)
            else:
                _swap(tmp, path)  # tmp now holds the old export, removed below
            _fsync_dir(path.parent)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _carry_over(old: Path, new: Path) -> None:
    """Hard-link (or copy) into ``new`` the files of ``old`` that ``new`` does not have."""
    for f in old.rglob("*"):
        dest = new / f.relative_to(old)
        if f.is_dir() or dest.exists() or f.is_symlink():
            continue
        dest.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.link(f, dest)
        except OSError:
            shutil.copy2(f, dest)


def _swap(a: Path, b: Path) -> None:
    """Exchange two folders atomically where the system can, else by two renames."""
    libc = _libc()
    if libc is not None:
        at_fdcwd, rename_exchange = -100, 2
        if libc.renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b),
                          rename_exchange) == 0:
            return
        if ctypes.get_errno() not in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
            raise OSError(ctypes.get_errno(), os.strerror(ctypes.get_errno()), str(b))
    aside = Path(tempfile.mkdtemp(prefix=f".{b.name}.", suffix=".tmp", dir=b.parent))
    aside.rmdir()
    os.replace(b, aside)
    os.replace(a, b)
    os.replace(aside, a)


def _libc():
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int,
                                   ctypes.c_char_p, ctypes.c_uint]
        return libc
    except (OSError, AttributeError):
        return None


def _remove_stale(path: Path, pattern: str) -> None:
    """Remove the temporaries (``pattern``) a killed writer left beside ``path``."""
    for old in path.parent.glob(pattern):
        if old.is_dir() and not old.is_symlink():
            shutil.rmtree(old, ignore_errors=True)
        else:
            old.unlink(missing_ok=True)


def glob_escape(name: str) -> str:
    return "".join(f"[{c}]" if c in "*?[" else c for c in name)


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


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
