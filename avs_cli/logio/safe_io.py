"""One output discipline for everything avs writes: fresh folders, atomic files, a lock.

- :func:`create_run_folder` makes the folder a run (or any command's outputs) goes into: a new
  or empty folder, never an existing non-empty one unless ``force``, which builds the new
  contents in a sibling temporary folder and swaps it in when the block ends (the old contents
  stay until then). A lock file held with ``flock`` for the block's duration keeps a second
  process out of the folder (it gets one line, and writes nothing).
- :func:`write_atomic` and :func:`atomic_path` write a file as a temp file in the same folder
  (opened ``O_EXCL | O_NOFOLLOW``), fsynced, then renamed over the name: a reader sees the old
  file or the whole new one, and a symlink or folder at the name is refused, never followed.
- :func:`new_file` opens a log file that must not exist yet (``O_EXCL | O_NOFOLLOW``).
- :func:`check_apart` refuses an output that is, holds, or sits inside one of the command's
  inputs; "the same file" means the same inode (a hard link is the same file).

Nothing here deletes what it did not write, except what ``force`` was asked to replace.
OSErrors become :class:`~avs_cli.errors.OutputError` lines naming the path and what to do
(:func:`output_error`).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import os
import secrets
import shutil
import stat
from collections.abc import Iterable, Iterator
from pathlib import Path
from types import TracebackType
from typing import IO, Final

from avs_cli.errors import OutputError

#: The lock file inside a folder being written; removed when the writer finishes.
LOCK_NAME: Final = ".avs-lock"
#: Linux renameat2 flag: swap two paths atomically.
_RENAME_EXCHANGE: Final = 2
_AT_FDCWD: Final = -100


def output_error(path: str | Path, error: OSError, kept: str = "") -> OutputError:
    """One line for an OSError on output ``path``: what went wrong and what to do."""
    code = error.errno
    where = Path(error.filename) if getattr(error, "filename", None) else Path(path)
    if code == errno.ENOSPC or code == errno.EDQUOT:
        return OutputError(
            f"{where}: the disk is full; {kept or 'nothing of this output was kept'}; free space and run again"
        )
    if code in (errno.EACCES, errno.EPERM, errno.EROFS):
        return OutputError(f"{where}: not writable ({error.strerror}); choose another output path")
    if code == errno.ENOTDIR:
        return OutputError(f"{where}: a part of the path is a file, not a folder; choose another output path")
    if code == errno.EISDIR:
        return OutputError(f"{where} is a folder; give a file name")
    if code == errno.EEXIST:
        return OutputError(f"{where} exists; choose another output path")
    if code == errno.ENOENT:
        return OutputError(f"cannot create {where}: its folder {where.parent} does not exist")
    if code == errno.ELOOP:
        return OutputError(f"{where} is a symlink; avs does not write through a symlink")
    return OutputError(f"{where}: cannot write: {error.strerror or error}")


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _refuse_non_file(path: Path) -> None:
    """OutputError if something other than a regular file is at ``path`` (symlinks included)."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    except OSError as error:
        raise output_error(path, error) from error
    if stat.S_ISLNK(st.st_mode):
        raise OutputError(
            f"{path} is a symlink; avs does not write through a symlink (remove it or choose another path)"
        )
    if stat.S_ISDIR(st.st_mode):
        raise OutputError(f"{path} is a folder, not a file; avs does not replace a folder it did not write")
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(f"{path} is not a regular file; choose another output path")


def _temp_name(path: Path) -> Path:
    # the suffix stays last: writers such as matplotlib pick the format from it
    return path.with_name(f".{path.stem}.{os.getpid()}-{secrets.token_hex(4)}.tmp{path.suffix}")


def write_atomic(path: str | Path, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` as temp file + fsync + rename; returns ``path``.

    A symlink, folder or other non-file at ``path`` is refused (never followed or removed).
    """
    path = Path(path)
    payload = data.encode() if isinstance(data, str) else bytes(data)
    with atomic_path(path) as temp:
        fd = os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        try:
            view = memoryview(payload)
            while view:
                written = os.write(fd, view)
                view = view[written:]
            os.fsync(fd)
        finally:
            os.close(fd)
    return path


@contextlib.contextmanager
def atomic_path(path: str | Path, kept: str = "") -> Iterator[Path]:
    """A fresh temp path next to ``path`` for writers that take a file name (matplotlib,
    rerun, rosbags): renamed over ``path`` when the block ends cleanly, removed otherwise.

    OSErrors in the block become one-line OutputErrors naming ``path``.
    """
    path = Path(path)
    _refuse_non_file(path)
    temp = _temp_name(path)
    try:
        yield temp
        _refuse_non_file(path)  # nothing may have appeared there meanwhile
        os.replace(temp, path)
        _fsync_dir(path.parent)
    except OSError as error:
        _remove_quietly(temp)
        raise output_error(path, error, kept) from error
    except BaseException:
        _remove_quietly(temp)
        raise


def _remove_quietly(path: Path) -> None:
    with contextlib.suppress(OSError):
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()


def new_file(path: str | Path) -> IO[bytes]:
    """``path`` opened for writing; it must not exist yet (never a symlink followed)."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
    except OSError as error:
        raise output_error(path, error) from error
    return os.fdopen(fd, "wb")


def refuse_existing(path: str | Path, what: str = "output") -> None:
    """OutputError if anything (a file, folder, symlink, even a dangling one) is at ``path``."""
    path = Path(path)
    if os.path.lexists(path):
        kind = "a symlink" if path.is_symlink() else "a folder" if path.is_dir() else "a file"
        raise OutputError(f"{what} {path} exists ({kind}); avs does not overwrite it: remove it or choose another path")


# -- inputs and outputs apart ----------------------------------------------------------------


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def _within(inner: Path, outer: Path) -> bool:
    return inner == outer or outer in inner.parents


def check_apart(output: str | Path, inputs: Iterable[str | Path], what: str = "--out") -> None:
    """OutputError if ``output`` is one of ``inputs`` (the same inode, e.g. a hard link), lies
    inside an input folder (a bag), or holds an input (a folder that would be replaced)."""
    output = Path(output)
    out_resolved = output.resolve()
    for source in inputs:
        source = Path(source)
        src_resolved = source.resolve()
        if _same_file(output, source) or out_resolved == src_resolved:
            raise OutputError(
                f"{what} {output} is the input {source} itself (the same file): that would overwrite"
                " its input; choose another path"
            )
        if source.is_dir() and _within(out_resolved, src_resolved):
            raise OutputError(f"{what} {output} is inside the input {source}; avs never writes into its input")
        if _within(src_resolved, out_resolved):
            raise OutputError(f"{what} {output} holds the input {source}; choose an output folder apart from it")
        if source.is_dir() and output.exists():
            # a hard-linked file inside an input bag is still the input
            for member in source.iterdir():
                if _same_file(output, member):
                    raise OutputError(
                        f"{what} {output} is the file {member} of the input (the same file); choose another path"
                    )


# -- run folders -----------------------------------------------------------------------------


class FolderBusy(OutputError):
    """Another process holds the folder's lock."""


def _busy_message(folder: Path, fd: int) -> str:
    owner = ""
    with contextlib.suppress(OSError, ValueError, IndexError):
        owner = f" (pid {int(os.pread(fd, 32, 0).decode().split()[0])})"
    return f"{folder} is being written by another avs process{owner}; choose another --out"


def _busy_holder(folder: Path) -> str | None:
    """The busy message if a live process holds the lock file of ``folder``, else None (no
    lock file, or a stale one that no process holds)."""
    try:
        fd = os.open(folder / LOCK_NAME, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return _busy_message(folder, fd)
    finally:
        os.close(fd)
    return None


def is_held(folder: Path) -> bool:
    """Whether a live process is writing ``folder`` now (holds its lock file)."""
    return _busy_holder(folder) is not None


def _refuse_if_busy(folder: Path) -> None:
    """FolderBusy if a live process holds the lock file of ``folder`` (a stale one is fine)."""
    message = _busy_holder(folder)
    if message is not None:
        raise FolderBusy(message)


def _lock(folder: Path) -> tuple[int, Path]:
    """Hold the lock file of ``folder``; FolderBusy if another process holds it."""
    lock = folder / LOCK_NAME
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        except OSError as error:
            raise output_error(lock, error) from error
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            message = _busy_message(folder, fd)
            os.close(fd)
            raise FolderBusy(message) from None
        # the holder before us may have unlinked the file as it finished: lock the live one
        try:
            same = os.path.samestat(os.fstat(fd), os.lstat(lock))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return fd, lock


def _entries(folder: Path) -> list[str]:
    return sorted(name for name in os.listdir(folder) if name != LOCK_NAME)


def _exchange(a: Path, b: Path) -> bool:
    """Swap ``a`` and ``b`` in one step (Linux renameat2); False where unavailable."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    result = renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if result != 0:
        code = ctypes.get_errno()
        if code in (errno.ENOSYS, errno.EINVAL):
            return False
        raise OSError(code, os.strerror(code), str(b))
    return True


class RunFolder:
    """An output folder being written: write into :attr:`work`; the outputs end up in
    :attr:`path`. A context manager: entering takes the lock, a clean exit (or :meth:`commit`)
    puts the outputs in place and releases it; an error exit removes a ``force`` build folder
    (the old contents stay) and releases the lock."""

    def __init__(self, path: Path, force: bool, keep_on_error: bool = True) -> None:
        self.path = path
        self.force = force
        self.keep_on_error = keep_on_error
        self.work = path
        self._locks: list[tuple[int, Path]] = []
        self._done = False
        #: the folders this RunFolder made (removed again if abandoned empty)
        self._made: list[Path] = []

    # ------------------------------------------------------------------------------------
    def open(self) -> RunFolder:
        path = self.path
        try:
            _refuse_symlink_folder(path)
            if path.exists() and not path.is_dir():
                raise OutputError(f"{path} exists and is a file, not a folder; choose another --out")
            if path.is_dir():
                _refuse_if_busy(path)
                self._refuse_unless_empty()
            missing = [p for p in (path, *path.parents) if not os.path.lexists(p)]
            path.mkdir(parents=True, exist_ok=True)
            self._made = missing
            self._locks.append(_lock(path))
            existing = self._refuse_unless_empty()  # again: another process may have written
            if existing:
                self.work = path.with_name(f".{path.name}.avs-new-{os.getpid()}-{secrets.token_hex(3)}")
                self.work.mkdir()
                self._locks.append(_lock(self.work))
        except OSError as error:
            self._release()
            raise output_error(path, error) from error
        except BaseException:
            self._release()
            raise
        return self

    def _refuse_unless_empty(self) -> list[str]:
        existing = _entries(self.path)
        if existing and not self.force:
            self._release()
            shown = ", ".join(existing[:3]) + (", ..." if len(existing) > 3 else "")
            raise OutputError(
                f"{self.path} exists and is not empty ({shown}); choose another --out, or give --force to replace it"
            )
        return existing

    def commit(self) -> Path:
        """Put the outputs in place (swap in a ``force`` build) and release the lock."""
        if self._done:
            return self.path
        try:
            if self.work != self.path:
                self._swap()
            _fsync_dir(self.path)
        except OSError as error:
            raise output_error(self.path, error, kept=f"the new outputs are in {self.work}") from error
        finally:
            self._release()
        return self.path

    def abandon(self) -> None:
        """Release the lock; a ``force`` build folder (all ours) is removed, the old outputs stay."""
        if self._done:
            return
        if self.work != self.path:
            _remove_quietly(self.work)
        elif not self.keep_on_error:  # the folder was new or empty: all of it is ours
            for name in _entries(self.path):
                _remove_quietly(self.path / name)
        self._release()
        for folder in self._made:  # innermost first; only while empty: never what others wrote
            with contextlib.suppress(OSError):
                os.rmdir(folder)

    def _swap(self) -> None:
        old = self.path.with_name(f".{self.path.name}.avs-old-{os.getpid()}-{secrets.token_hex(3)}")
        if _exchange(self.work, self.path):
            old = self.work  # after the exchange the build folder's name holds the old contents
        else:
            os.rename(self.path, old)
            os.rename(self.work, self.path)
        with contextlib.suppress(OSError):
            (self.path / LOCK_NAME).unlink()
        shutil.rmtree(old, ignore_errors=True)
        self.work = self.path

    def _release(self) -> None:
        self._done = True
        for fd, lock in self._locks:
            with contextlib.suppress(OSError):
                # unlinked while still held (a late opener sees it is not the live file)
                if os.path.samestat(os.fstat(fd), os.lstat(lock)):
                    os.unlink(lock)
            with contextlib.suppress(OSError):
                os.close(fd)
        self._locks = []

    def __enter__(self) -> RunFolder:
        if not self._locks and not self._done:
            self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.abandon()


def _refuse_symlink_folder(path: Path) -> None:
    if path.is_symlink():
        raise OutputError(f"{path} is a symlink; give the folder itself as --out")


def create_run_folder(path: str | Path, force: bool = False, keep_on_error: bool = True) -> RunFolder:
    """Create (or take, if empty) the output folder ``path`` and lock it; see :class:`RunFolder`.

    An existing non-empty folder is refused unless ``force``, which replaces its contents
    atomically when the block ends. A folder another process is writing is refused either way
    (:class:`FolderBusy`). A block that ends in an error keeps what it wrote (a run's log up
    to the failure) unless ``keep_on_error`` is False; a folder it made and left empty goes.
    """
    return RunFolder(Path(path), force, keep_on_error).open()
