"""How robot-ipp writes a file: the new content goes to a temporary file beside the target and
replaces it only once complete and synced, so a crash, Ctrl-C or a full disk never leaves a
half-written file where a good one was, nor a temporary file behind.

- A link is written through: the file it names is replaced, not the link.
- A file replaced keeps its mode (a new one gets the umask's).
- A stream is written in place, without truncation: a path that exists and is no regular file
  (a device such as /dev/null, a FIFO), or one of the aliases of an open file descriptor
  (/dev/stdout, /dev/stderr, /dev/fd/N, /proc/PID/fd/N, /proc/thread-self/fd/N), which may be a
  shell's ``>`` or ``>>`` into a regular file whose other lines must stay. An alias of this
  process's own descriptor is written through a copy of it (one offset with what the command
  prints). Renaming over a device would put a file where it was.
- The temporary name is the target's with ``.PID.tmp`` added, created exclusively, so a folder
  or another process's file of that name is never written over.
- An OSError names the target, not the temporary file.
"""

from __future__ import annotations

import errno
import os
import re
import stat
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

TMP_EXTRA = 32
"""the most bytes a temporary name adds to its target's (``.PID.tmp`` and a counter; world
build's staging folder ``.NAME.building-XXXXXXXX``): a target's name must leave this much room
below the file system's limit"""

_FD_ALIAS = re.compile(r"/dev/(stdout|stderr|fd/\d+)|/proc/(self|thread-self|\d+)(?:/task/\d+)?/fd/(\d+)")


def _alias(path: str | Path) -> re.Match | None:
    """``path``, or a link on the way from it to its file, spelled as an alias of a file
    descriptor (/dev/stdout, /dev/fd/N, /proc/PID/fd/N); links are followed one step at a time,
    since realpath would go past the alias to the file behind it."""
    p = str(path)
    for _ in range(40):
        here = os.path.join(os.path.realpath(os.path.dirname(os.path.abspath(p))), os.path.basename(p))
        m = _FD_ALIAS.fullmatch("/" + here.lstrip("/"))
        if m is not None or not os.path.islink(here):
            return m
        p = os.path.join(os.path.dirname(here), os.readlink(here))
    return None


def is_stream(path: str | Path) -> bool:
    """Whether ``path`` is written in place: it exists and is no regular file or folder (a
    device, a FIFO, a socket), or it is an alias of an open file descriptor (/dev/stdout ...,
    or a link to one)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)) or _alias(path) is not None


def own_descriptor(path: str | Path) -> int | None:
    """The descriptor of this process that ``path`` is an alias of (/dev/stdout: 1, /dev/fd/N,
    /proc/self/fd/N: N), or None. Opened afresh, it would get an offset of its own, and a shell's
    ``> file`` would then have the command's later lines written over what this writes."""
    m = _alias(path)
    if m is None:
        return None
    if m.group(1) is not None:
        return {"stdout": 1, "stderr": 2}.get(m.group(1)) or int(m.group(1).split("/")[1])
    return int(m.group(3)) if m.group(2) in ("self", "thread-self", str(os.getpid())) else None


def mode_of(path: str | Path) -> int | None:
    """The permission bits of the regular file at ``path`` (what a file written in its place
    keeps), or None where there is none."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return stat.S_IMODE(st.st_mode) if stat.S_ISREG(st.st_mode) else None


def flush_standard_streams() -> None:
    """Flush Python's stdout and stderr before their descriptors are written by other means;
    either may be None (closed by the shell, ``>&-``)."""
    for std in (sys.stdout, sys.stderr):
        if std is not None:
            std.flush()


def _claim(target: Path) -> tuple[Path, int]:
    """A new empty file beside ``target`` for its next content, made with O_EXCL, with the mode of
    the file it will replace (the umask's for a new one): its path and open descriptor."""
    for k in range(100):
        tmp = target.with_name(f"{target.name}.{os.getpid()}{f'-{k}' if k else ''}.tmp")
        try:
            fd = os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
        except FileExistsError:
            continue
        try:
            mode = mode_of(target)
            if mode is not None:
                os.fchmod(fd, mode)
        except BaseException:
            os.close(fd)
            tmp.unlink(missing_ok=True)
            raise
        return tmp, fd
    raise FileExistsError(errno.EEXIST, "no free temporary name beside it", str(target))


def _named(e: OSError, path, own: tuple[str, ...] = ()) -> OSError:
    """``e`` naming ``path`` where it names no file or one of ``own`` (the temporary file), so
    that the line says which output failed; an error about another file (an input read inside
    the block) is left as it is."""
    if e.errno is None or (e.filename is not None and str(e.filename) not in own):
        return e
    return OSError(e.errno, e.strerror, str(path))  # (OSError picks the errno's subclass again)


@contextmanager
def replacing(path: str | Path, mode: str = "w", newline: str | None = None) -> Iterator[IO]:
    """An open file (``mode`` "w" or "wb") for the new content of ``path``. Leaving the block
    without an exception syncs it and moves it over ``path``; an exception (KeyboardInterrupt, a
    full disk) removes it and leaves ``path`` as it was. The folder of the file it names is made
    if missing."""
    if mode not in ("w", "wb"):
        raise ValueError(f"replacing writes a whole file: mode 'w' or 'wb', not {mode!r}")
    if is_stream(path):
        with _stream(path, mode, newline) as fh:
            yield fh
        return
    target = Path(os.path.realpath(path))
    if target.is_symlink():  # realpath stops at a loop of links
        raise OSError(errno.ELOOP, os.strerror(errno.ELOOP), str(path))
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp, fd = _claim(target)
    except OSError as e:
        raise _named(e, path) from None
    try:
        with open(fd, mode, newline=newline) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException as e:
        tmp.unlink(missing_ok=True)
        if isinstance(e, OSError):
            raise _named(e, path, (str(tmp),)) from None
        raise


@contextmanager
def _stream(path, mode: str, newline: str | None) -> Iterator[IO]:
    """``path``, a stream, open for writing in place: through a copy of this process's own
    descriptor where it is an alias of one, else opened without truncation."""
    own = own_descriptor(path)
    try:
        if own is not None:
            flush_standard_streams()
        fd = os.dup(own) if own is not None else os.open(path, os.O_WRONLY | os.O_APPEND)
    except OSError as e:
        raise _named(e, path) from None
    try:
        fh = open(fd, mode, newline=newline)
    except BaseException:
        os.close(fd)
        raise
    try:
        with fh:
            yield fh
    except OSError as e:
        raise _named(e, path) from None


def write_text(path: str | Path, text: str) -> None:
    """``text`` as the whole new content of ``path``, through ``replacing``."""
    with replacing(path) as fh:
        fh.write(text)
