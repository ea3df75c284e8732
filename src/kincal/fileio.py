"""Crash-safe file writing, bounded reading of inputs, and file hashing.

Results of a calibration are often copied straight to a robot controller, so
a file that kincal writes is either complete or not there at all: data are
written to a temporary file in the destination directory, flushed to disk and
then renamed over the destination in one atomic step.
"""

from __future__ import annotations

import errno
import os
import stat
import uuid

from .errors import KincalInputError

__all__ = ["atomic_write_bytes", "atomic_write_text", "file_sha256", "json_loads", "new_file", "new_folder"]


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# Read once at import: os.umask can only be queried by setting it, which is
# not safe to do while other threads create files.
_UMASK = _current_umask()


# tempfile.mkstemp / mkdtemp without importing tempfile, which loads shutil, bz2, lzma and random
# (~3 ms of every writing command's start).
_CREATE_FLAGS = os.O_RDWR | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_BINARY", 0)


def _exclusive(directory, prefix: str, suffix: str, make) -> str:
    """``make(path)`` on an unused name ``directory/prefix<random>suffix``; the absolute path.
    ``make`` fails with ``FileExistsError`` when the name is taken, and another name is tried."""
    for _ in range(100):
        path = os.path.abspath(os.path.join(directory, f"{prefix}{uuid.uuid4().hex[:12]}{suffix}"))
        try:
            make(path)
        except FileExistsError:
            continue
        return path
    raise FileExistsError(errno.EEXIST, "no unused name found", os.fspath(directory))


def new_file(directory: str | os.PathLike, prefix: str = "", suffix: str = "") -> tuple[int, str]:
    """Create a new file ``directory/prefix<random>suffix`` (mode 0o600, opened read-write,
    never an existing file or a symbolic link), as :func:`tempfile.mkstemp`: ``(fd, absolute path)``."""
    fd = []
    path = _exclusive(directory, prefix, suffix, lambda p: fd.append(os.open(p, _CREATE_FLAGS, 0o600)))
    return fd[0], path


def new_folder(directory: str | os.PathLike, prefix: str = "", suffix: str = "") -> str:
    """Create a new folder ``directory/prefix<random>suffix`` (mode 0o700), as
    :func:`tempfile.mkdtemp`; its absolute path."""
    return _exclusive(directory, prefix, suffix, lambda p: os.mkdir(p, 0o700))


def atomic_write_bytes(path: str | os.PathLike, data) -> None:
    """Write `data` to `path` atomically.

    The bytes go to a temporary file in the same directory, which is flushed
    and ``fsync``-ed and then renamed onto `path` with :func:`os.replace`.
    Readers see either the old file or the complete new one, never a partial
    file.  If anything fails, the temporary file is removed and the exception
    propagates; an existing file at `path` is then left untouched.

    Parameters
    ----------
    path : str or path-like
        Destination file.  Its directory must exist.
    data : bytes or iterable of bytes
        File content, whole or in blocks written one after the other (a large file need not be
        held in memory at once; an exception while making a block leaves `path` untouched).

    Notes
    -----
    A new file gets the usual permissions (``0o666`` less the process umask);
    an existing file keeps its permission bits.
    """
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    try:
        mode = stat.S_IMODE(os.stat(path).st_mode)
    except FileNotFoundError:
        mode = 0o666 & ~_UMASK
    fd, tmp = new_file(directory, f".{os.path.basename(path)}.", ".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            for block in (data,) if isinstance(data, (bytes, bytearray, memoryview)) else data:
                fh.write(block)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError) and exc.filename is None and exc.errno is not None:
            # A failed write() names no file: name the one being written (the caller's path).
            raise OSError(exc.errno, exc.strerror, path) from None
        raise
    _fsync_directory(directory)


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> None:
    """Write `text` to `path` atomically.

    Same guarantees as :func:`atomic_write_bytes`.  Line endings are written
    exactly as they appear in `text` (no platform translation).

    Parameters
    ----------
    path : str or path-like
        Destination file.  Its directory must exist.
    text : str
        File content.
    encoding : str, default "utf-8"
        Text encoding.
    """
    atomic_write_bytes(path, text.encode(encoding))


#: Largest measurement/targets CSV read, bytes (a million poses take ~150 MB).
MAX_TABLE_BYTES = 1 << 30


def read_input(path: str | os.PathLike, limit: int, what: str, text: bool = True, label: str | None = None) -> bytes:
    """Read an input file whole, refusing what cannot be the file named by ``what``.

    A path like ``/dev/zero`` or a mistyped device name would otherwise be read until memory runs
    out; the read stops at ``limit`` bytes and, for a text file, at the first NUL byte.

    Parameters
    ----------
    path : str or path-like
        The input.
    limit : int
        Largest size accepted, bytes.
    what : str
        What the file should be, for the error line ("a CSV file", "a CAL.json").
    text : bool
        The file is text: a NUL byte means binary data.
    label : str, optional
        The name the error lines give the file (default: `path`).

    Raises
    ------
    KincalInputError
        Missing, a folder, unreadable, larger than ``limit`` or, for text, binary.
    """

    file = os.fsdecode(os.fspath(path)) if label is None else label
    chunks, size = [], 0
    try:
        with open(path, "rb") as fh:
            while chunk := fh.read(min(1 << 20, limit + 1 - size)):
                if text and b"\0" in chunk:
                    data = b"".join(chunks) + chunk
                    if data.startswith(b"PK\x03\x04"):
                        hint = "this looks like an Excel workbook: give it the extension .xlsx, or export it as CSV"
                    elif data.startswith((b"\xff\xfe", b"\xfe\xff")):
                        hint = "this is UTF-16 text: save it as UTF-8"
                    else:
                        hint = f"check the path: {what} is expected here"
                    at = size + chunk.index(b"\0")
                    raise KincalInputError(f"binary data (a NUL byte at offset {at}), not {what}", file=file,
                                           hint=hint)
                chunks.append(chunk)
                size += len(chunk)
                if size > limit:
                    raise KincalInputError(f"larger than the {limit} bytes {what} may have", file=file,
                                           hint=f"check that this is {what}")
    except FileNotFoundError:
        raise KincalInputError("file not found", file=file, hint="check the path and the file name") from None
    except IsADirectoryError:
        raise KincalInputError("is a directory, not a file", file=file, hint="give the path of the file") from None
    except PermissionError:
        raise KincalInputError("permission denied", file=file, hint="check the file's access rights") from None
    except OSError as exc:
        raise KincalInputError(f"cannot read the file ({exc.strerror or exc})", file=file,
                               hint="check the path and the storage device") from None
    return b"".join(chunks)


def file_sha256(path: str | os.PathLike) -> str:
    """Return the SHA-256 digest of a file's content.

    Parameters
    ----------
    path : str or path-like
        File to hash.

    Returns
    -------
    str
        Lower-case hexadecimal digest (64 characters).
    """
    import hashlib  # here, not at start-up: only the checksum writers need it

    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _fsync_directory(directory: str) -> None:
    # Make the rename itself durable.  Not possible on every platform or
    # file system (e.g. Windows); the data are already safe in that case.
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def json_loads(text: str, **kwargs):
    """``json.loads(text, **kwargs)`` that also returns the first key found twice in one object
    (None if none): the second would silently win, an edit the reader would ignore.

    Returns
    -------
    (object, str or None)
    """
    import json

    twice = []

    def pairs_hook(pairs):
        out = {}
        for k, v in pairs:
            if k in out and not twice:
                twice.append(k)
            out[k] = v
        return out

    data = json.loads(text, object_pairs_hook=pairs_hook, **kwargs)
    return data, (twice[0] if twice else None)
