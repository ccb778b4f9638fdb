"""The one exception type that the CLI turns into a single line and exit code 2, and the checks
of what a user gives: the types of values read from JSON (world and plan files), and what a
path is (a folder, nothing, or which kind of robot-ipp file)."""

import math
import re
import sys
from collections.abc import Iterator
from contextlib import contextmanager


class UserError(Exception):
    """Bad input from a user: the message says what is wrong and what to do."""


def no_file(path, what: str) -> str:
    """Why ``path`` (a ``what``: "recording", "checkpoint", ...) is not a file to read: a folder,
    something else that is no regular file (a pipe, a device: read more than once here), or
    nothing there."""
    import os

    if os.path.isdir(path):
        return f"{what} {path} is a folder, not a file"
    if os.path.exists(path):
        return f"{what} {path} is not a regular file (a pipe or a device?); save it to a file first"
    return f"{what} {path} does not exist"


#: what a file begins with, by the kind of file robot-ipp writes (and "a CSV table": a first line
#: that is a header of column names, as every CSV robot-ipp writes has)
FILE_KINDS = {"an MCAP recording": (b"\x89MCAP",), "a PNG figure": (b"\x89PNG",),
              "a checkpoint": (b"PK\x03\x04",), "a JSON file": (b"{", b"[")}
CSV_HEADER = re.compile(rb"[A-Za-z_][A-Za-z0-9_]*(,[A-Za-z_][A-Za-z0-9_]*)+\r?\n")


def file_kind(path) -> str | None:
    """Which of FILE_KINDS (or "a CSV table") ``path`` holds, by its first bytes; None: unreadable,
    or another kind."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError:
        return None
    kind = next((k for k, magics in FILE_KINDS.items() if head.lstrip().startswith(magics)), None)
    return kind or ("a CSV table" if CSV_HEADER.match(head) else None)


def is_int(v) -> bool:
    """A JSON integer (not a bool, not 8.0)."""
    return isinstance(v, int) and not isinstance(v, bool)


def shown(v, width: int = 40) -> str:
    """``repr(v)`` cut to ``width`` characters, for a message quoting a user's value."""
    r = repr(v)
    return r if len(r) <= width else r[: width - 3] + "..."


def is_number(v) -> bool:
    """A finite JSON number (not a bool; an integer too large for a float is not finite)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM (a scheduler's stop, ``kill PID``) raises KeyboardInterrupt as Ctrl-C does, so the
    cleanup of whatever runs (temporary files, a staging folder, a sweep's workers) happens; by
    default it would end the process at once. An ignore set by whoever started us stays; off the
    main thread, where Python cannot set handlers, nothing changes."""
    import signal
    import threading

    old = signal.getsignal(signal.SIGTERM)
    ours = old not in (signal.SIG_IGN, None) and threading.current_thread() is threading.main_thread()
    if ours:
        signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        yield
    finally:
        if ours:
            signal.signal(signal.SIGTERM, old)


@contextmanager
def one_line_exit(prog: str, interrupted: str = "interrupted") -> Iterator[None]:
    """A script's body: a UserError becomes the line ``prog: message`` on stderr and exit status 2,
    Ctrl-C the line ``prog: interrupted`` and 130; never a traceback (the benchmark scripts' mains)."""
    try:
        yield
    except UserError as e:
        print(f"{prog}: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    except KeyboardInterrupt:
        print(f"{prog}: {interrupted}", file=sys.stderr)
        raise SystemExit(130) from None
