"""How robot-ipp writes a file: the new content goes to a temporary file beside the target and
replaces it only once complete and synced, so a crash, Ctrl-C or a full disk never leaves a
half-written file where a good one was, nor a temporary file behind.

- A link is written through: the file it names is replaced, not the link.
- A file replaced keeps its mode (a new one gets the umask's).
- A stream is written in place, without truncation: a path that exists and is no regular file
  (a device such as /dev/null, a FIFO), or one of the aliases of an open file descriptor
  (/dev/stdout, /dev/stderr, /dev/fd/N, /proc/PID/fd/N), which may be a shell's ``>`` or ``>>``
  into a regular file whose other lines must stay. An alias of this process's own descriptor
  is written through a copy of it (one offset with what the command prints). Renaming over a
  device would put a file where it was.
- The temporary name is the target's with ``.PID.tmp`` added, created exclusively, so a folder
  or another process's file of that name is never written over.
- An OSError names the target, not the temporary file.
"""

from __future__ import annotations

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

_FD_ALIAS = re.compile(r"/dev/(stdout|stderr|fd/\d+)|/proc/(self|\d+)/fd/(\d+)")


def is_stream(path: str | Path) -> bool:
    """Whether ``path`` is written in place: it exists and is no regular file or folder (a
    device, a FIFO, a socket), or it is an alias of an open file descriptor (/dev/stdout ...)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)) or bool(_FD_ALIAS.fullmatch(os.path.abspath(path)))


def _own_descriptor(path: str | Path) -> int | None:
    """The descriptor of this process that ``path`` is an alias of (/dev/stdout: 1, /dev/fd/N,
    /proc/self/fd/N: N), or None. Opened afresh, it would get an offset of its own, and a shell's
    ``> file`` would then have the command's later lines written over what this writes."""
    m = _FD_ALIAS.fullmatch(os.path.abspath(path))
    if m is None:
        return None
    if m.group(1) is not None:
        return {"stdout": 1, "stderr": 2}.get(m.group(1)) or int(m.group(1).split("/")[1])
    return int(m.group(3)) if m.group(2) in ("self", str(os.getpid())) else None


def _claim(target: Path) -> Path:
    """A new empty file beside ``target`` for its next content, made with O_EXCL, with the mode of
    the file it will replace (the umask's for a new one)."""
    for k in range(100):
        tmp = target.with_name(f"{target.name}.{os.getpid()}{f'-{k}' if k else ''}.tmp")
        try:
            os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
        except FileExistsError:
            continue
        try:
            os.chmod(tmp, stat.S_IMODE(os.stat(target).st_mode))
        except FileNotFoundError:
            pass
        return tmp
    raise FileExistsError(f"no free temporary name beside {target}")


@contextmanager
def replacing(path: str | Path, mode: str = "w", newline: str | None = None) -> Iterator[IO]:
    """An open file (``mode`` "w" or "wb") for the new content of ``path``. Leaving the block
    without an exception syncs it and moves it over ``path``; an exception (KeyboardInterrupt, a
    full disk) removes it and leaves ``path`` as it was."""
    if mode not in ("w", "wb"):
        raise ValueError(f"replacing writes a whole file: mode 'w' or 'wb', not {mode!r}")
    if is_stream(path):
        fd = _own_descriptor(path)
        if fd is not None:  # our own stdout, say: a copy of it shares its offset, so nothing is written over
            sys.stdout.flush()
            sys.stderr.flush()
        with open(os.dup(fd) if fd is not None else os.open(path, os.O_WRONLY | os.O_APPEND), mode,
                  newline=newline) as fh:
            yield fh
        return
    target = Path(os.path.realpath(path))
    if target.is_symlink():  # realpath stops at a loop of links
        raise OSError(40, "Too many levels of symbolic links", str(path))
    try:
        tmp = _claim(target)
    except OSError as e:
        if e.errno is None:
            raise
        raise OSError(e.errno, e.strerror, str(path)) from None
    try:
        with open(tmp, mode, newline=newline) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException as e:
        tmp.unlink(missing_ok=True)
        if isinstance(e, OSError) and e.errno is not None:  # (OSError picks the subclass of the errno again)
            raise OSError(e.errno, e.strerror, str(path)) from None
        raise


def write_text(path: str | Path, text: str) -> None:
    """``text`` as the whole new content of ``path``, through ``replacing``."""
    with replacing(path) as fh:
        fh.write(text)
