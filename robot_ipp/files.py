"""How robot-ipp writes a file: the new content goes to a temporary file beside the target and
replaces it only once complete, so a crash, Ctrl-C or a full disk never leaves a half-written
file where a good one was, nor a temporary file behind.

- A link is written through: the file it names is replaced, not the link.
- A path that exists and is no regular file (a device such as /dev/null, a FIFO), or any path
  under /dev or /proc (/dev/stdout), is written in place: renaming over it would put a file where
  the device was.
- The temporary name is the target's with ``.PID.tmp`` (and the suffix a writer needs, such as
  ``.png``) added, created exclusively, so a folder or another process's file of that name is
  never written over.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

TMP_EXTRA = 32
"""the most bytes a temporary name adds to its target's (``.PID.tmp``, a counter and a suffix
such as ``.png``): a target's name must leave this much room below the file system's limit"""


def is_stream(path: str | Path) -> bool:
    """Whether ``path`` is written in place: it exists and is no regular file or folder (a device,
    a FIFO, a socket), or it lies under /dev or /proc (``/dev/stdout`` may be a shell's ``>>``
    into a regular file, whose earlier lines a rename would lose)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)) or os.path.abspath(path).startswith(("/dev/", "/proc/"))


def _claim(target: Path, suffix: str) -> Path:
    """A new empty file beside ``target`` for its next content, made with O_EXCL (the umask's mode)."""
    for k in range(100):
        tmp = target.with_name(f"{target.name}.{os.getpid()}{f'-{k}' if k else ''}.tmp{suffix}")
        try:
            os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
            return tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name beside {target}")


@contextmanager
def replacing(path: str | Path, suffix: str = "") -> Iterator[Path]:
    """The path to write the new content of ``path`` to (by name: ``open(tmp, "w")``,
    ``savefig(tmp)``, ``torch.save(obj, tmp)``). Leaving the block without an exception moves it
    over ``path``; an exception (KeyboardInterrupt, a full disk) removes it and leaves ``path`` as
    it was. ``suffix``: what the temporary name must end with (a writer that picks its format by
    the extension)."""
    if is_stream(path):
        yield Path(path)
        return
    target = Path(os.path.realpath(path))
    tmp = _claim(target, suffix)
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(path: str | Path, text: str) -> None:
    """``text`` as the whole new content of ``path``, through ``replacing``."""
    with replacing(path) as tmp:
        Path(tmp).write_text(text)
