"""The one way the package writes a file or a folder for a user.

Every user-facing output (episode and scenario JSON, posterior CSVs, PNG/GIF/PDF figures, policy
checkpoints, the reproduction's and the study's folders) goes through this module, which promises:

* **Regular files only.** A destination that exists and is a folder, a FIFO, a device, a socket or
  a symbolic link is refused with an :class:`~ppl_publicself.errors.InputError` before any work;
  a special file is never replaced.
* **No torn or half-written files.** Data go to a temporary file with a unique name in the
  destination's own folder, are flushed to disk (``fsync``) and then renamed over the
  destination (``os.replace``, atomic on POSIX). A reader sees the old file or the new one, and
  two writers of one path never collide. On any failure, ``KeyboardInterrupt`` included, the
  temporary file is removed and the destination is left as it was.
* **Checks first.** :func:`check_writable` finds a bad destination (parent is a file, folder
  read-only or not creatable, destination a folder, special file or link) in microseconds, so
  commands call it before a long computation rather than after.
* **Folders swapped whole.** :func:`output_folder` stages a folder of results beside the
  destination and swaps it in at the end (old aside, new in, old deleted), so an interrupted run
  leaves an earlier result exactly as it was.
* **No stale temporaries.** Temporary names carry the writer's process id (``.NAME.PID-*``); a
  later write of the same name removes those whose process is gone (killed by SIGKILL, a power
  cut), and puts back an earlier folder a killed swap had set aside.

::

    check_writable("post.csv", field="--out")        # before the work
    write_text("report.md", text)
    with output_path("fig.pdf") as tmp:              # for libraries that want a file name
        fig.savefig(tmp, format="pdf")
    with output_folder("reproduction", known={"report.md", "figures"}) as stage:
        write_text(stage / "report.md", text)
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import signal
import stat
import tempfile
import threading
from pathlib import Path
from typing import Any, Iterable, Iterator

from .errors import InputError

__all__ = ["check_writable", "check_folder_writable", "output_path", "output_folder", "write_bytes",
           "write_text", "write_json", "strict_json", "json_text"]


def _kind_of(mode: int) -> str | None:
    """What a non-regular file is, in words (``None`` for a regular file)."""
    if stat.S_ISREG(mode):
        return None
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISLNK, "a symbolic link"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def _lstat(path: Path) -> os.stat_result | None:
    """``os.lstat`` of ``path``, or ``None`` when nothing is there."""
    try:
        return os.lstat(path)
    except FileNotFoundError:
        return None
    except NotADirectoryError:  # a parent is a file; reported by _check_parent
        return None


def _check_parent(path: Path, field: str) -> None:
    """Refuse when the folder that would hold ``path`` cannot exist or cannot be written.

    The nearest existing ancestor must be a folder we may create entries in; missing folders
    below it are created by the writer."""
    parent = path.parent
    missing = []
    while True:
        st = _lstat(parent)
        if st is not None:
            break
        if parent.parent == parent:
            raise InputError(field, str(path), "no folder on this path exists; give a path in an existing folder")
        missing.append(parent)
        parent = parent.parent
    if stat.S_ISLNK(st.st_mode):
        st = os.stat(parent)  # a link to a folder is fine as a parent: we never replace it
    if not stat.S_ISDIR(st.st_mode):
        raise InputError(field, str(path), f"{str(parent)!r} is a file, not a folder; give a path inside a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        what = "cannot be created: " if missing else ""
        raise InputError(field, str(path), f"{what}the folder {str(parent)!r} is read-only for this user; "
                                           "give a path in a folder you can write to")


def check_writable(path: str | os.PathLike, field: str = "path") -> Path:
    """Refuse (:class:`InputError` naming ``field``) a destination this module would not write.

    ``path`` may be new or an existing regular file. Refused: an existing folder, FIFO, device,
    socket or symbolic link; a parent that is a file; a folder that is read-only or cannot be
    created. Returns ``path`` as a :class:`~pathlib.Path`. Call it before long work."""
    path = Path(path)
    st = _lstat(path)
    if st is not None:
        kind = _kind_of(st.st_mode)
        if kind == "a folder":
            raise InputError(field, str(path), "is a folder; give the path of a file to write")
        if kind is not None:
            raise InputError(field, str(path), f"is {kind}; this command writes only regular files, and never replaces "
                                               "a special file or a link; give the path of a regular file")
    _check_parent(path, field)
    return path


def check_folder_writable(path: str | os.PathLike, field: str = "path", *, known: Iterable[str] = ()) -> Path:
    """Refuse (:class:`InputError` naming ``field``) a destination :func:`output_folder` would not replace.

    ``path`` may be new, an empty folder, or a folder holding only entries named in ``known``
    (an earlier result of the same command). Refused: a file, a link, a special file, the current
    folder or one above it, a folder holding anything else (it would be deleted by the swap), and
    a parent that is a file or read-only."""
    path = Path(path)
    st = _lstat(path)
    if st is not None:
        kind = _kind_of(st.st_mode)
        if kind is None:
            raise InputError(field, str(path), "is a file; give the path of a folder to write the results into")
        if kind != "a folder":
            raise InputError(field, str(path), f"is {kind}; give the path of a real folder (not a link), or a new name")
        here = Path.cwd().resolve()
        if path.resolve() == here or path.resolve() in here.parents:
            raise InputError(field, str(path), "is the current folder or one above it; the results replace the "
                                               "folder whole, so give a new folder name such as 'reproduction'")
        known = set(known)
        foreign = sorted(n for n in os.listdir(path) if n not in known)
        if foreign:
            raise InputError(field, str(path), f"the folder holds {foreign[0]!r}, which this command did not write; "
                                               "the results replace the folder whole, so give a new or empty folder, or "
                                               "move that file out")
    _check_parent(path, field)
    return path


def _new_mode(path: Path) -> int:
    """Permission bits for a new output: the existing file's, else ``0o666`` less the umask."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        return 0o666 & ~_umask()


def _fsync_folder(folder: Path) -> None:
    """Flush a folder's entries (the rename) to disk, where the platform allows it."""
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


def _stage_prefix(path: Path) -> str:
    """The start of a temporary name beside ``path``: ``.NAME.PID-`` (the writer's process id, so a
    later run can tell a temporary whose writer is gone, e.g. killed by SIGKILL, from one in use)."""
    return f".{path.name}.{os.getpid()}-"


def _owner_gone(pid: int) -> bool:
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except (PermissionError, OverflowError, OSError):
        return False  # another user's process (alive), or a number no process can have
    return False


def _clear_stale(path: Path, suffix: str) -> None:
    """Remove the temporaries ``.NAME.PID-*SUFFIX`` beside ``path`` whose process ``PID`` is gone.

    A ``.old`` folder holds an earlier result set aside during a swap: where its writer died before
    the new result came in (``path`` missing), the earlier result is moved back to ``path`` instead."""
    prefix = f".{path.name}."
    try:
        entries = [e for e in os.listdir(path.parent) if e.startswith(prefix) and e.endswith(suffix)]
    except OSError:
        return
    for entry in entries:
        pid, dash, rand = entry[len(prefix):len(entry) - len(suffix)].partition("-")
        # exactly PID-RANDOM (tempfile's letters): not another output's name that starts with this one's
        if not (pid.isdigit() and dash and rand and all(c.isalnum() or c == "_" for c in rand)):
            continue
        if not _owner_gone(int(pid)):
            continue
        stale = path.parent / entry
        st = _lstat(stale)
        if st is None or stat.S_ISLNK(st.st_mode):
            continue
        with contextlib.suppress(OSError):
            if stat.S_ISDIR(st.st_mode):
                if suffix == ".old" and _lstat(path) is None and _lstat(stale / path.name) is not None:
                    os.rename(stale / path.name, path)
                shutil.rmtree(stale)
            elif stat.S_ISREG(st.st_mode):
                stale.unlink()


@contextlib.contextmanager
def output_path(path: str | os.PathLike, field: str = "path") -> Iterator[Path]:
    """A temporary file name beside ``path``, renamed over ``path`` when the block ends without error.

    For libraries that write to a file name (PIL, matplotlib, torch, pandas). The temporary name
    is unique (``tempfile.mkstemp`` in the destination's folder) and keeps ``path``'s suffix, so
    suffix-sniffing writers see the right type. The file is flushed to disk before the rename; on
    any exception it is removed and ``path`` is untouched."""
    path = check_writable(path, field)
    path.parent.mkdir(parents=True, exist_ok=True)
    _clear_stale(path, f".tmp{path.suffix}")
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=_stage_prefix(path), suffix=f".tmp{path.suffix}")
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, _new_mode(path))
        check_writable(path, field)  # nothing special appeared there meanwhile
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(e, OSError) and e.filename is None:  # e.g. a full disk during write(): name the file
            raise OSError(e.errno, e.strerror or str(e), str(path)) from e
        raise
    _fsync_folder(path.parent)


def write_bytes(path: str | os.PathLike, data: bytes, field: str = "path") -> None:
    """Write ``data`` to ``path`` through :func:`output_path` (atomic, regular files only)."""
    with output_path(path, field) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)


def write_text(path: str | os.PathLike, text: str, field: str = "path") -> None:
    """Write ``text`` as UTF-8 to ``path`` through :func:`output_path`."""
    write_bytes(path, text.encode("utf-8"), field)


def strict_json(obj: Any) -> Any:
    """``obj`` with every non-finite float (NaN, +/-inf, numpy's too) as ``None``: JSON has no
    such numbers, and a missing number is ``null``. Numpy scalars and arrays become Python ones;
    tuples become lists."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: strict_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict_json(v) for v in obj]
    tolist = getattr(obj, "tolist", None)  # numpy scalars and arrays, torch tensors
    if callable(tolist) and not isinstance(obj, (str, bytes)):
        return strict_json(tolist())
    return obj


def json_text(obj: Any, **kw) -> str:
    """``obj`` as strict JSON (``null`` for NaN and infinities; never a bare ``NaN``)."""
    return json.dumps(strict_json(obj), allow_nan=False, **kw)


def write_json(path: str | os.PathLike, obj: Any, field: str = "path") -> None:
    """Write ``obj`` as indented, strict JSON (with a final newline) to ``path`` through
    :func:`output_path`: NaN and infinities are written ``null`` (JSON has no such numbers)."""
    write_text(path, json_text(obj, indent=1) + "\n", field)


@contextlib.contextmanager
def _interrupts_held() -> Iterator[list]:
    """Hold Ctrl-C (SIGINT) back for a few statements that must not be split.

    Yields a list that records each SIGINT that arrived meanwhile; the caller raises
    ``KeyboardInterrupt`` once it has finished. Only the main thread can install signal handlers;
    elsewhere nothing is held."""
    caught: list = []
    if threading.current_thread() is not threading.main_thread():
        yield caught
        return
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield caught
    finally:
        signal.signal(signal.SIGINT, previous)


def _swap_in(stage: Path, path: Path) -> None:
    """Replace folder ``path`` (if any) by folder ``stage``: old aside, new in, old deleted.

    Ctrl-C during the two renames is held until they are done (and the old folder deleted), so
    ``path`` always holds one whole result."""
    aside = None
    with _interrupts_held() as caught:
        if _lstat(path) is not None:
            aside = Path(tempfile.mkdtemp(dir=path.parent, prefix=_stage_prefix(path), suffix=".old"))
            os.rename(path, aside / path.name)
        try:
            os.rename(stage, path)
        except BaseException:
            if aside is not None:
                os.rename(aside / path.name, path)
                shutil.rmtree(aside, ignore_errors=True)
            raise
        _fsync_folder(path.parent)
        if aside is not None:
            shutil.rmtree(aside, ignore_errors=True)
    if caught:
        raise KeyboardInterrupt


@contextlib.contextmanager
def output_folder(path: str | os.PathLike, field: str = "path", *, known: Iterable[str] = ()) -> Iterator[Path]:
    """A staging folder beside ``path`` that replaces ``path`` whole when the block ends without error.

    Write every result into the yielded folder (through the file writers above). On success the
    earlier folder at ``path``, if any, is renamed aside, the staging folder renamed in, and the
    earlier one deleted; on any exception (``KeyboardInterrupt`` included) the staging folder is
    deleted and ``path`` is left byte-identical. ``known`` names the entries an earlier result may
    hold (see :func:`check_folder_writable`)."""
    path = check_folder_writable(path, field, known=known)
    path.parent.mkdir(parents=True, exist_ok=True)
    _clear_stale(path, ".partial")
    _clear_stale(path, ".old")
    stage = Path(tempfile.mkdtemp(dir=path.parent, prefix=_stage_prefix(path), suffix=".partial"))
    try:
        os.chmod(stage, 0o777 & ~_umask())
        yield stage
        check_folder_writable(path, field, known=known)
        _swap_in(stage, path)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise


def _umask() -> int:
    """The process's file-creation mask."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
