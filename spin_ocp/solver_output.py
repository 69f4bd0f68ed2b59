"""Keep CasADi's own messages away from the user unless asked (``--verbose``).

CasADi prints its warnings (e.g. ``CasADi - ... WARNING("...: NaN detected for output ...")``)
through Python's ``sys.stderr`` / ``sys.stdout``, in several pieces per message. While
:func:`casadi_messages_hidden` is active, every message that starts a line with ``"CasADi - "``
is dropped up to its end of line; everything else (the program's own output, progress bars)
passes through unchanged. A failed solve then reaches the user as spin_ocp's own one-line error.
Ipopt's iteration log is governed separately by the solvers' ``print_level`` (0 unless verbose).
"""

from __future__ import annotations

import contextlib
import sys

CASADI_PREFIX = "CasADi - "


class _Filter:
    """A text stream that drops CasADi's messages and forwards everything else to ``stream``."""

    def __init__(self, stream):
        self._stream = stream
        self._line_start = True
        self._dropping = False
        self.dropped = 0  #: number of CasADi messages dropped

    def write(self, text):
        n = len(text)
        while text:
            if self._dropping:
                cut = text.find("\n")
                if cut < 0:
                    return n
                self._dropping, self._line_start, text = False, True, text[cut + 1:]
                continue
            if self._line_start and text.startswith(CASADI_PREFIX):
                self._dropping = True
                self.dropped += 1
                continue
            self._stream.write(text)
            self._line_start = text.endswith("\n")
            return n
        return n

    def flush(self):
        self._stream.flush()

    def __getattr__(self, name):  # isatty, fileno, encoding, ... of the real stream
        return getattr(self._stream, name)


@contextlib.contextmanager
def casadi_messages_hidden(enabled=True):
    """Within the block, drop CasADi's messages from ``sys.stdout`` and ``sys.stderr`` (no-op if
    not ``enabled``). Yields the two filters (their ``dropped`` counts)."""
    if not enabled:
        yield ()
        return
    old = sys.stdout, sys.stderr
    filters = (_Filter(sys.stdout), _Filter(sys.stderr))
    sys.stdout, sys.stderr = filters
    try:
        yield filters
    finally:
        if sys.stdout is filters[0]:
            sys.stdout = old[0]
        if sys.stderr is filters[1]:
            sys.stderr = old[1]
