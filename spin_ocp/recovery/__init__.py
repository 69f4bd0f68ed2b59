"""Optimal spin recovery by direct multiple shooting.

- :mod:`.problem` — :class:`RecoveryProblem` (what is wanted) and :func:`load_recovery_problem`;
- :mod:`.transcription` — multiple shooting NLP (how it is discretised);
- :mod:`.baselines` — the spin state, adaptive re-simulation and the two conventional recoveries;
- :mod:`.solve` — homotopy, infeasibility diagnosis, re-simulation (honesty check).

Nothing here builds CasADi objects at import time.
"""

from .problem import (InitialSpin, PathLimits, RecoveryProblem, TerminalConditions, TranscriptionOptions,
                      load_recovery_problem)


def solve_recovery(problem, **kw):
    """See :func:`spin_ocp.recovery.solve.solve_recovery`."""
    from .solve import solve_recovery as _solve

    return _solve(problem, **kw)


def __getattr__(name):
    if name in ("RecoveryInfeasibleError", "RecoveryResult"):
        from . import solve

        return getattr(solve, name)
    raise AttributeError(name)


__all__ = ["InitialSpin", "PathLimits", "RecoveryProblem", "TerminalConditions", "TranscriptionOptions",
           "load_recovery_problem", "solve_recovery", "RecoveryInfeasibleError", "RecoveryResult"]
