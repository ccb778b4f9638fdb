"""The one exception type that the CLI turns into a single line and exit code 2."""

import sys
from collections.abc import Iterator
from contextlib import contextmanager


class UserError(Exception):
    """Bad input from a user: the message says what is wrong and what to do."""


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
