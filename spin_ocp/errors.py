"""Errors that name the problem and say what to try."""


class SpinOcpError(Exception):
    """Base class of every error spin_ocp raises on purpose."""


class TableError(SpinOcpError):
    """A table file is malformed: names the file, the table and the problem."""

    def __init__(self, path, table, problem, hint=""):
        self.path, self.table, self.problem = str(path), table, problem
        msg = f"{path}: table '{table}': {problem}"
        super().__init__(msg + (f" ({hint})" if hint else ""))


class InputError(SpinOcpError):
    """A number given to spin_ocp (CLI argument, problem-file key, API argument) is refused: not a
    finite number, outside its physical range, or a control outside the aircraft's travel.
    ``name``, ``value`` and ``allowed`` say which, what it was and what is accepted
    (see :mod:`spin_ocp.validation`)."""

    name = value = allowed = None


class AircraftError(SpinOcpError):
    """An aircraft definition (aircraft.toml or its folder) is missing or invalid."""


class ProblemFileError(InputError):
    """A problem file (TOML under problems/) is malformed."""


class ControlLimitError(InputError):
    """A control was asked for outside its limits."""


class TrimError(SpinOcpError):
    """A trim or equilibrium NLP did not converge; carries the closest point found."""

    def __init__(self, message, closest=None):
        super().__init__(message)
        self.closest = closest


class ConvergenceError(SpinOcpError):
    """An iterative solve did not converge."""


class DepartureError(SpinOcpError):
    """A simulated flight left the sideslip envelope the model is built for (a departure);
    ``t_s`` is when (the first output point with |beta| above the limit)."""

    def __init__(self, message, t_s=None):
        super().__init__(message)
        self.t_s = t_s
