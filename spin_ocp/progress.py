"""Progress bars for long runs (recovery OCP, atlas cells, continuation points, calibration, ...).

One call for every caller::

    from spin_ocp.progress import progress

    for cell in progress(cells, desc="atlas cells", unit="cell"):
        ...
    with progress(total=max_iter, desc="Ipopt", unit="it") as bar:   # manual updates
        bar.update(1); bar.set_postfix_str("obj 1.2e-3")

Bars are drawn by tqdm on stderr, and only when they help: by default only if stderr is a
terminal, never in a pipe, a log file, CI or a test. ``enabled`` forces them on or off; the CLI's
``--quiet`` turns them off for everything below it with :func:`progress_enabled` (a context
variable: scoped to the block and the thread, no module state is changed). Disabled, the same
calls return a silent stand-in with the same small API (iteration, ``update``,
``set_postfix_str``, ``set_description``, ``echo``, ``close``, context manager).
"""

from __future__ import annotations

import contextlib
import contextvars
import sys

_ENABLED = contextvars.ContextVar("spin_ocp_progress_enabled", default=None)


@contextlib.contextmanager
def progress_enabled(enabled):
    """Within the block, progress bars are on (True), off (False) or automatic (None)."""
    token = _ENABLED.set(enabled)
    try:
        yield
    finally:
        _ENABLED.reset(token)


def bars_on(enabled=None) -> bool:
    """Whether a bar asked for with ``enabled`` is drawn: ``enabled`` if given, else the value of
    the enclosing :func:`progress_enabled`, else whether stderr is a terminal."""
    if enabled is None:
        enabled = _ENABLED.get()
    if enabled is None:
        isatty = getattr(sys.stderr, "isatty", None)
        enabled = bool(isatty and isatty())
    return bool(enabled)


class Silent:
    """The stand-in for a disabled bar: iterates its iterable, ignores updates."""

    active = False

    def __init__(self, iterable=None, total=None):
        self.iterable, self.total, self.n = iterable, total, 0

    def __iter__(self):
        return iter(self.iterable if self.iterable is not None else ())

    def update(self, n=1):
        self.n += n

    def set_postfix_str(self, s="", refresh=True):
        pass

    def set_description(self, desc=None, refresh=True):
        pass

    def echo(self, say, *args):
        """Call ``say(*args)`` (e.g. ``print``) — with a live bar, without tearing it."""
        say(*args)

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


class _Bar(Silent):
    """A live tqdm bar (on stderr) behind the :class:`Silent` API."""

    active = True

    def __init__(self, tqdm_bar):
        self._bar = tqdm_bar
        self.iterable, self.total = tqdm_bar.iterable, tqdm_bar.total

    def __iter__(self):
        return iter(self._bar)

    @property
    def n(self):
        return self._bar.n

    def update(self, n=1):
        self._bar.update(n)

    def set_postfix_str(self, s="", refresh=True):
        self._bar.set_postfix_str(s, refresh=refresh)

    def set_description(self, desc=None, refresh=True):
        self._bar.set_description(desc, refresh=refresh)

    def echo(self, say, *args):
        with self._bar.external_write_mode():
            say(*args)

    def close(self):
        self._bar.close()


def progress(iterable=None, total=None, desc="", enabled=None, unit="it", leave=False):
    """A progress bar over ``iterable`` (or for manual ``update`` calls with ``total``, which may
    be None when unknown); ``desc`` labels it, ``unit`` names one step. See :func:`bars_on` for
    when it is drawn; returns a :class:`Silent` stand-in otherwise."""
    if total is None and iterable is not None and hasattr(iterable, "__len__"):
        total = len(iterable)
    if not bars_on(enabled):
        return Silent(iterable, total)
    from tqdm import tqdm

    return _Bar(tqdm(iterable, total=total, desc=desc, unit=unit, leave=leave, file=sys.stderr,
                     dynamic_ncols=True))


def ipopt_iteration_callback(n_x, n_g, n_p, on_iteration):
    """A CasADi ``iteration_callback`` for ``nlpsol`` (NLP with ``n_x`` variables, ``n_g``
    constraints, ``n_p`` parameters) that calls ``on_iteration()`` once per Ipopt iteration, e.g.
    ``bar.update``. Keep a reference to it as long as the solver lives. CasADi is imported here,
    on first use, never when this module is imported."""
    import casadi as ca

    class _IterationCallback(ca.Callback):
        def __init__(self):
            ca.Callback.__init__(self)
            self.construct("progress_iteration_callback", {})

        def get_n_in(self):
            return ca.nlpsol_n_out()

        def get_n_out(self):
            return 1

        def get_name_in(self, i):
            return ca.nlpsol_out(i)

        def get_name_out(self, i):
            return "ret"

        def get_sparsity_in(self, i):
            n = {"f": 1, "x": n_x, "lam_x": n_x, "g": n_g, "lam_g": n_g, "p": n_p, "lam_p": n_p}
            return ca.Sparsity.dense(n.get(ca.nlpsol_out(i), 0), 1)

        def eval(self, arg):
            on_iteration()
            return [0]

    return _IterationCallback()
