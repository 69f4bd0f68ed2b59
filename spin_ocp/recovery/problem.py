"""Declaration of an optimal spin-recovery problem, apart from its transcription (rockit style).

A :class:`RecoveryProblem` says *what* is wanted: the aircraft, the developed spin it starts
from, the objective, the terminal "recovered" conditions, the path limits, the control limits
and rate limits, and the bounds on the free final time. How it is discretised and solved lives
in :mod:`spin_ocp.recovery.transcription` and :mod:`spin_ocp.recovery.solve`.

Everything is SI and radians; degrees and feet appear only in the TOML file
(:func:`load_recovery_problem`), with the unit in the key.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import ControlLimitError, ProblemFileError, SpinOcpError
from ..units import DEG, FT, KT

OBJECTIVES = ("min_altitude_loss", "min_time")
INTEGRATORS = ("rk4", "cvodes")
HESSIANS = ("exact", "limited-memory")
#: default re-simulation tolerance, same units as the mismatch keys of spin_ocp.recovery.solve
RESIM_TOLERANCE = {"max_V_mps": 0.2, "max_angles_deg": 0.5, "max_rates_radps": 0.02, "max_altitude_m": 2.0,
                   "max_attitude_deg": 0.5}


@dataclass(frozen=True)
class InitialSpin:
    """The developed spin the recovery starts from.

    Either the pro-spin controls and altitude (the steady spin is trimmed at them), or an explicit
    13-state ``state`` (then the controls are the ones held in that state).
    """

    de: float = -25 * DEG
    dr: float = -25 * DEG
    da: float = 0.0
    thrust_N: float = 0.0
    altitude_m: float = 10000 * FT
    state: tuple | None = None  #: explicit 13-state (SI); None -> steady-spin trim

    @property
    def u(self) -> np.ndarray:
        return np.array([self.de, self.dr, self.da, self.thrust_N])

    def describe(self) -> dict:
        d = {"de_deg": self.de / DEG, "dr_deg": self.dr / DEG, "da_deg": self.da / DEG,
             "thrust_N": self.thrust_N, "altitude_m": self.altitude_m, "altitude_ft": self.altitude_m / FT}
        if self.state is not None:
            d["explicit_state"] = list(self.state)
        return d


@dataclass(frozen=True)
class TerminalConditions:
    """'Recovered' at the final time: alpha <= alpha_max, |p|,|q|,|r| <= rate_tol, gamma >= gamma_min;
    with ``accel_tol`` also |pdot|,|qdot|,|rdot| <= accel_tol, so that the final controls, held
    afterwards, hold the final rates (without it the schedule may end, say, on a forward stick
    that stops the pull-out's pitch rate at T and pitches the nose down after it)."""

    alpha_max: float = 15 * DEG
    rate_tol: float = 0.1  #: rad/s
    gamma_min: float = 0.0
    accel_tol: float | None = None  #: rad/s^2; None: no condition on the angular accelerations


@dataclass(frozen=True)
class PathLimits:
    """Limits along the path; None takes the aircraft's envelope (n_min, n_max, Vne)."""

    alpha_min: float = -20 * DEG
    alpha_max: float = 95 * DEG  #: the data base is extrapolated beyond its tested 0..90 deg
    beta_max: float = 30 * DEG
    n_min: float | None = None
    n_max: float | None = None
    V_max: float | None = None


@dataclass(frozen=True)
class TranscriptionOptions:
    """How to discretise and solve (read by the transcription, carried for the problem file)."""

    N: int = 100
    integrator: str = "rk4"
    substeps: int = 2
    hessian: str = "exact"
    max_iter: int = 500
    tol: float = 1e-6
    fixed_point_tol: float = 1e-2  #: alpha-dot loop tolerance in the NLP, bound over |beta| <= beta_max (2 iterations)
    print_level: int = 0
    threads: int = 2
    #: "auto" (compiled C when a compiler exists), True or False (CasADi's virtual machine); None:
    #: $SPIN_OCP_COMPILE or "auto" (see spin_ocp.compiled)
    compile: object = None
    #: allowed re-simulation mismatch (adaptive CVODES vs the optimiser's nodes) per state group;
    #: keys of RESIM_TOLERANCE, missing ones take its defaults
    resim_tolerance: dict = field(default_factory=dict)


@dataclass(frozen=True)
class BaselineOptions:
    """Parameters of the two conventional recoveries simulated as baselines (and initial guess)."""

    standard_de_forward: float = 10 * DEG  #: stick forward after the anti-spin rudder
    standard_de_delay_s: float = 1.0
    standard_stop_rate: float = 0.35  #: yaw rate |r| (rad/s) below which the rotation counts as stopped
    standard_pull_de: float = -12 * DEG  #: elevator of the pull-out
    report_neutral_delay_s: float = 3.5  #: report: anti-spin rudder at 45 s, trim controls at 48.5 s
    report_trim_speed_mps: float = 90 * KT  #: glide trim whose controls the report returns to
    t_max_s: float = 60.0


ROBUST_OBJECTIVES = ("worst", "mean")


@dataclass(frozen=True)
class RobustOptions:
    """One control schedule optimised over ``scenarios`` table perturbations at once.

    Each scenario's tables are drawn from ``uncertainty_model`` (see spin_ocp.uncertainty.model,
    every sigma times ``sigma_scale``) with ``seed``; the objective is the ``worst`` or the ``mean``
    altitude lost over the scenarios (spin_ocp.recovery.robust).
    """

    scenarios: int = 4
    objective: str = "worst"
    uncertainty_model: str = "problems/uncertainty_default.toml"
    sigma_scale: float = 1.0
    seed: int = 0

    def __post_init__(self):
        if isinstance(self.scenarios, bool) or not isinstance(self.scenarios, int) or self.scenarios < 1:
            raise ProblemFileError(f"[robust] scenarios must be an integer >= 1, got {self.scenarios!r}")
        if self.objective not in ROBUST_OBJECTIVES:
            raise ProblemFileError(f"[robust] objective {self.objective!r} unknown; choose one of {ROBUST_OBJECTIVES}")
        if not self.sigma_scale > 0:
            raise ProblemFileError(f"[robust] sigma_scale must be > 0, got {self.sigma_scale!r}")


@dataclass(frozen=True)
class RecoveryProblem:
    """An optimal spin recovery: declared, not yet transcribed."""

    aircraft: object
    initial: InitialSpin = field(default_factory=InitialSpin)
    objective: str = "min_altitude_loss"
    control_rate_weight: float = 1e-3  #: regulariser on the control rates (dimensionless weight)
    time_weight: float = 1e-2  #: small weight on T in min_altitude_loss (picks the earliest recovery)
    terminal: TerminalConditions = field(default_factory=TerminalConditions)
    path: PathLimits = field(default_factory=PathLimits)
    T_min_s: float = 2.0
    T_max_s: float = 30.0
    thrust: str = "fixed"  #: 'fixed' (held at the spin's thrust, 0 by default) or 'free'
    limits: dict | None = None  #: {'de': (lo, hi), ...} rad; None -> the aircraft's
    rate_limits: dict | None = None  #: {'de': rad/s, ...}; None -> the aircraft's
    thrust_rate_Nps: float = 3000.0
    options: TranscriptionOptions = field(default_factory=TranscriptionOptions)
    baselines: BaselineOptions = field(default_factory=BaselineOptions)
    name: str = "recovery"
    robust: RobustOptions | None = None  #: None: the nominal tables only

    def __post_init__(self):
        self._check_numbers()
        if self.objective not in OBJECTIVES:
            raise ProblemFileError(f"objective {self.objective!r} unknown; choose one of {OBJECTIVES}")
        if self.options.integrator not in INTEGRATORS:
            raise ProblemFileError(f"integrator {self.options.integrator!r} unknown; choose one of {INTEGRATORS}")
        if self.options.hessian not in HESSIANS:
            raise ProblemFileError(f"hessian {self.options.hessian!r} unknown; choose one of {HESSIANS}")
        if not 0 < self.T_min_s < self.T_max_s:
            raise ProblemFileError(f"need 0 < T_min_s < T_max_s, got {self.T_min_s}, {self.T_max_s}")
        if self.thrust not in ("fixed", "free"):
            raise ProblemFileError(f"thrust must be 'fixed' or 'free', got {self.thrust!r}")
        if self.robust is not None and self.thrust != "fixed":
            raise ProblemFileError("a [robust] recovery holds the thrust at the spin's thrust: set thrust = \"fixed\" "
                                   "(thrust = \"free\" is solved by spin-ocp recover, without [robust])")
        if self.options.N < 4 or self.options.substeps < 1:
            raise ProblemFileError("need N >= 4 intervals and substeps >= 1")
        for k, v in self.options.resim_tolerance.items():
            if k not in RESIM_TOLERANCE or not v > 0:
                raise ProblemFileError(f"resim_tolerance: unknown key {k!r} or non-positive value {v!r}; "
                                       f"keys {sorted(RESIM_TOLERANCE)}")
        self._check_control_limits()

    def _check_numbers(self):
        """Every number finite and in its physical range (:mod:`spin_ocp.validation`), before any build."""
        from .. import validation as check

        E = ProblemFileError
        num = lambda name, v, lo=-np.inf, hi=np.inf, **kw: check.number(name, v, lo, hi, error=E, **kw)
        ini, ac = self.initial, self.aircraft
        check.altitude("[initial_spin] altitude_m", ini.altitude_m, error=E)
        check.thrust(ac, "[initial_spin] thrust_N", ini.thrust_N, error=E)
        if ini.state is not None:
            check.state("[initial_spin] state", ini.state, error=E)
        tc, pl, o, b = self.terminal, self.path, self.options, self.baselines
        num("[terminal] alpha_max_deg", tc.alpha_max / DEG, -90.0, 90.0, unit="deg")
        num("[terminal] rate_tol_radps", tc.rate_tol, 0.0, unit="rad/s", open_lo=True)
        num("[terminal] gamma_min_deg", tc.gamma_min / DEG, -90.0, 90.0, unit="deg")
        if tc.accel_tol is not None:
            num("[terminal] accel_tol_radps2", tc.accel_tol, 0.0, unit="rad/s^2", open_lo=True)
        num("[path] alpha_min_deg", pl.alpha_min / DEG, -90.0, 180.0, unit="deg")
        num("[path] alpha_max_deg", pl.alpha_max / DEG, pl.alpha_min / DEG, 180.0, unit="deg", open_lo=True)
        num("[path] beta_max_deg", pl.beta_max / DEG, 0.0, 90.0, unit="deg", open_lo=True)
        for key, v, lo, hi in (("n_min", pl.n_min, -np.inf, 1.0), ("n_max", pl.n_max, 1.0, np.inf),
                               ("V_max_mps", pl.V_max, 0.0, np.inf)):
            if v is not None:
                num(f"[path] {key}", v, lo, hi, open_lo=key == "V_max_mps")
        num("[time] T_min_s", self.T_min_s, 0.0, unit="s", open_lo=True)
        num("[time] T_max_s", self.T_max_s, self.T_min_s, unit="s", open_lo=True)
        num("[weights] control_rate", self.control_rate_weight, 0.0)
        num("[weights] time", self.time_weight, 0.0)
        num("[controls] thrust_rate_Nps", self.thrust_rate_Nps, 0.0, unit="N/s", open_lo=True)
        for key, v in (self.rate_limits or {}).items():
            num(f"[controls] {key}_rate_dps", v / DEG, 0.0, unit="deg/s", open_lo=True)
        for key, (lo, hi) in (self.limits or {}).items():
            num(f"[controls] {key}_deg min", lo / DEG, unit="deg")
            num(f"[controls] {key}_deg max", hi / DEG, unit="deg")
        check.integer("[transcription] N", o.N, 4, error=E)
        check.integer("[transcription] substeps", o.substeps, 1, error=E)
        check.integer("[transcription] max_iter", o.max_iter, 1, error=E)
        check.integer("[transcription] print_level", o.print_level, 0, 12, error=E)
        check.integer("[transcription] threads", o.threads, 1, error=E)
        num("[transcription] tol", o.tol, 0.0, 1.0, open_lo=True)
        num("[transcription] fixed_point_tol", o.fixed_point_tol, 0.0, 1.0, open_lo=True)
        for key, v in o.resim_tolerance.items():
            num(f"[transcription] resim_tol_{key[4:]}", v, 0.0, open_lo=True)
        for key in ("standard_de_delay_s", "report_neutral_delay_s"):
            num(f"[baselines] {key}", getattr(b, key), 0.0, unit="s")
        num("[baselines] t_max_s", b.t_max_s, 0.0, unit="s", open_lo=True)
        num("[baselines] standard_stop_rate_radps", b.standard_stop_rate, 0.0, unit="rad/s", open_lo=True)
        num("[baselines] standard_de_forward_deg", b.standard_de_forward / DEG, unit="deg")
        num("[baselines] standard_pull_de_deg", b.standard_pull_de / DEG, unit="deg")
        check.airspeed("[baselines] report_trim_speed_kt", b.report_trim_speed_mps / KT, "kt", error=E)

    def _check_control_limits(self):
        """The problem's [controls] limits must lie inside the aircraft's (which lie inside the tables')."""
        ac = self.aircraft.controls
        for n, lh in (self.limits or {}).items():
            if n not in ac.limits:
                raise ControlLimitError(f"control limits: unknown control {n!r}; known: {sorted(ac.limits)}")
            lo, hi = lh
            alo, ahi = ac.limits[n]
            if not lo < hi:
                raise ControlLimitError(f"control limits of {n}: need min < max, got [{lo / DEG:.4g}, {hi / DEG:.4g}] deg")
            if lo < alo - 1e-9 or hi > ahi + 1e-9:
                raise ControlLimitError(
                    f"control limits of {n} [{lo / DEG:.4g}, {hi / DEG:.4g}] deg exceed the aircraft's "
                    f"[{alo / DEG:.4g}, {ahi / DEG:.4g}] deg ({self.aircraft.name}); the recovery may only narrow "
                    f"them: set [controls] {n}_deg inside the aircraft's limits, or widen them in aircraft.toml "
                    "(within the tables' range)")
        for n, v in zip(("de", "dr", "da"), self.initial.u[:3]):
            alo, ahi = ac.limits[n]
            if not (alo - 1e-9 <= v <= ahi + 1e-9):
                raise ControlLimitError(
                    f"initial spin: {n} = {v / DEG:.4g} deg is outside the aircraft's limits [{alo / DEG:.4g}, "
                    f"{ahi / DEG:.4g}] deg ({self.aircraft.name}); set [initial_spin] {n}_deg inside them")
        lo, hi = self.control_limits()["de"]
        for key, v in (("standard_de_forward_deg", self.baselines.standard_de_forward),
                       ("standard_pull_de_deg", self.baselines.standard_pull_de)):
            if not (lo - 1e-9 <= v <= hi + 1e-9):
                raise ControlLimitError(
                    f"[baselines] {key} = {v / DEG:.4g} deg is outside the de limits [{lo / DEG:.4g}, "
                    f"{hi / DEG:.4g}] deg of this problem; choose an elevator deflection inside them")
        for n, r in (self.rate_limits or {}).items():
            if n not in ac.rate_limits:
                raise ControlLimitError(f"rate limits: unknown control {n!r}; known: {sorted(ac.rate_limits)}")
            if not r > 0:
                raise ControlLimitError(f"rate limit of {n} must be positive, got {r / DEG:.4g} deg/s; "
                                        f"set [controls] {n}_rate_dps > 0")

    # ---- resolved limits (SI) -------------------------------------------------------------
    def control_limits(self) -> dict:
        lim = dict(self.aircraft.controls.limits)
        lim.update(self.limits or {})
        return lim

    def resimulation_tolerance(self) -> dict:
        """Allowed re-simulation mismatch per state group (defaults updated by ``resim_tolerance``)."""
        tol = dict(RESIM_TOLERANCE)
        tol.update(self.options.resim_tolerance or {})
        return tol

    def control_rate_limits(self) -> dict:
        rl = dict(self.aircraft.controls.rate_limits)
        rl.update(self.rate_limits or {})
        return rl

    def envelope(self) -> tuple:
        """(n_min, n_max, V_max)."""
        env = self.aircraft.envelope
        p = self.path
        return (env.n_min if p.n_min is None else p.n_min, env.n_max if p.n_max is None else p.n_max,
                env.Vne_mps if p.V_max is None else p.V_max)

    def with_options(self, **kw) -> "RecoveryProblem":
        """A copy with some :class:`TranscriptionOptions` changed."""
        return replace(self, options=replace(self.options, **kw))

    def describe(self) -> dict:
        n_min, n_max, vmax = self.envelope()
        return {"objective": self.objective, "initial_spin": self.initial.describe(),
                "terminal": {"alpha_max_deg": self.terminal.alpha_max / DEG,
                             "rate_tol_radps": self.terminal.rate_tol,
                             "gamma_min_deg": self.terminal.gamma_min / DEG,
                             "accel_tol_radps2": self.terminal.accel_tol},
                "path": {"alpha_min_deg": self.path.alpha_min / DEG, "alpha_max_deg": self.path.alpha_max / DEG,
                         "beta_max_deg": self.path.beta_max / DEG, "n_min": n_min, "n_max": n_max,
                         "V_max_mps": vmax},
                "T_bounds_s": [self.T_min_s, self.T_max_s], "thrust": self.thrust,
                "control_limits_deg": {k: [v[0] / DEG, v[1] / DEG] for k, v in self.control_limits().items()},
                "rate_limits_dps": {k: v / DEG for k, v in self.control_rate_limits().items()},
                "weights": {"control_rate": self.control_rate_weight, "time": self.time_weight},
                "transcription": {"N": self.options.N, "integrator": self.options.integrator,
                                  "substeps": self.options.substeps, "hessian": self.options.hessian}}


# ---- problem files ------------------------------------------------------------------------------
_SECTIONS = {
    "": {"name", "aircraft", "objective", "thrust", "initial_spin", "terminal", "path", "time", "weights",
         "controls", "transcription", "baselines", "robust"},
    "initial_spin": {"de_deg", "dr_deg", "da_deg", "thrust_N", "altitude_ft", "altitude_m", "state"},
    "terminal": {"alpha_max_deg", "rate_tol_radps", "gamma_min_deg", "accel_tol_radps2"},
    "path": {"alpha_min_deg", "alpha_max_deg", "beta_max_deg", "n_min", "n_max", "V_max_mps"},
    "time": {"T_min_s", "T_max_s"},
    "weights": {"control_rate", "time"},
    "controls": {"de_deg", "dr_deg", "da_deg", "de_rate_dps", "dr_rate_dps", "da_rate_dps", "thrust_rate_Nps"},
    "transcription": {"N", "integrator", "substeps", "hessian", "max_iter", "tol", "fixed_point_tol",
                      "print_level", "threads", "compile"} | {f"resim_tol_{k[4:]}" for k in RESIM_TOLERANCE},
    "baselines": {"standard_de_forward_deg", "standard_de_delay_s", "standard_stop_rate_radps",
                  "standard_pull_de_deg", "report_neutral_delay_s", "report_trim_speed_kt", "t_max_s"},
    "robust": {"scenarios", "objective", "uncertainty_model", "sigma_scale", "seed"},
}


def _check(d, section, where):
    if not isinstance(d, dict):
        raise ProblemFileError(f"{where}: [{section}] must be a table")
    unknown = sorted(set(d) - _SECTIONS[section])
    if unknown:
        raise ProblemFileError(f"{where}: unknown key(s) {unknown} in [{section or 'top level'}]; "
                               f"allowed: {sorted(_SECTIONS[section])}")


def _num(d, key, where, default):
    if key not in d:
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ProblemFileError(f"{where}: '{key}' must be a number, got {v!r}")
    from .. import validation as check

    return check.number(f"{where}: {key}", v, error=ProblemFileError)


def _compile_option(tr, where, default):
    from ..compiled import compile_mode

    if "compile" not in tr:
        return default
    try:
        return compile_mode(tr["compile"], f"{where}: [transcription] compile")
    except SpinOcpError as exc:
        raise ProblemFileError(str(exc)) from None


def load_recovery_problem(path, aircraft=None) -> RecoveryProblem:
    """Read a recovery problem file (TOML, degrees/feet in unit-suffixed keys); unknown keys raise."""
    path = Path(path)
    where = str(path)
    try:
        cfg = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ProblemFileError(f"{where}: no such problem file; see problems/recovery_min_altitude.toml") from None
    except tomllib.TOMLDecodeError as exc:
        raise ProblemFileError(f"{where}: not valid TOML ({exc})") from None
    _check(cfg, "", where)
    for s in _SECTIONS:
        if s:
            _check(cfg.get(s, {}), s, where)
    if aircraft is None:
        from ..aircraft import load_aircraft

        aircraft = load_aircraft(cfg.get("aircraft", "wamira_like"))
    s = cfg.get("initial_spin", {})
    if "altitude_ft" in s and "altitude_m" in s:
        raise ProblemFileError(f"{where}: give altitude_ft or altitude_m in [initial_spin], not both")
    alt = _num(s, "altitude_m", where, _num(s, "altitude_ft", where, 10000.0) * FT)
    state = s.get("state")
    if state is not None and (not isinstance(state, list) or len(state) != 13):
        raise ProblemFileError(f"{where}: [initial_spin] state must be a list of 13 numbers (SI, rad)")
    init = InitialSpin(de=_num(s, "de_deg", where, -25.0) * DEG, dr=_num(s, "dr_deg", where, -25.0) * DEG,
                       da=_num(s, "da_deg", where, 0.0) * DEG, thrust_N=_num(s, "thrust_N", where, 0.0),
                       altitude_m=alt, state=None if state is None else tuple(float(v) for v in state))
    t = cfg.get("terminal", {})
    term = TerminalConditions(alpha_max=_num(t, "alpha_max_deg", where, 15.0) * DEG,
                              rate_tol=_num(t, "rate_tol_radps", where, 0.1),
                              gamma_min=_num(t, "gamma_min_deg", where, 0.0) * DEG,
                              accel_tol=_num(t, "accel_tol_radps2", where, None))
    p = cfg.get("path", {})
    pl = PathLimits(alpha_min=_num(p, "alpha_min_deg", where, -20.0) * DEG,
                    alpha_max=_num(p, "alpha_max_deg", where, 95.0) * DEG,
                    beta_max=_num(p, "beta_max_deg", where, 30.0) * DEG,
                    n_min=_num(p, "n_min", where, None), n_max=_num(p, "n_max", where, None),
                    V_max=_num(p, "V_max_mps", where, None))
    c = cfg.get("controls", {})
    limits, rates = {}, {}
    for n in ("de", "dr", "da"):
        if f"{n}_deg" in c:
            v = c[f"{n}_deg"]
            if not (isinstance(v, list) and len(v) == 2 and v[0] < v[1]):
                raise ProblemFileError(f"{where}: [controls] {n}_deg must be [min, max] with min < max")
            limits[n] = (v[0] * DEG, v[1] * DEG)
        if f"{n}_rate_dps" in c:
            rates[n] = _num(c, f"{n}_rate_dps", where, None) * DEG
    tr = cfg.get("transcription", {})
    d = TranscriptionOptions()
    opts = TranscriptionOptions(
        N=int(_num(tr, "N", where, d.N)), integrator=str(tr.get("integrator", d.integrator)),
        substeps=int(_num(tr, "substeps", where, d.substeps)), hessian=str(tr.get("hessian", d.hessian)),
        max_iter=int(_num(tr, "max_iter", where, d.max_iter)), tol=_num(tr, "tol", where, d.tol),
        fixed_point_tol=_num(tr, "fixed_point_tol", where, d.fixed_point_tol),
        print_level=int(_num(tr, "print_level", where, d.print_level)),
        threads=int(_num(tr, "threads", where, d.threads)),
        compile=_compile_option(tr, where, d.compile),
        resim_tolerance={k: _num(tr, f"resim_tol_{k[4:]}", where, None) for k in RESIM_TOLERANCE
                         if f"resim_tol_{k[4:]}" in tr})
    b = cfg.get("baselines", {})
    db = BaselineOptions()
    bo = BaselineOptions(
        standard_de_forward=_num(b, "standard_de_forward_deg", where, db.standard_de_forward / DEG) * DEG,
        standard_de_delay_s=_num(b, "standard_de_delay_s", where, db.standard_de_delay_s),
        standard_stop_rate=_num(b, "standard_stop_rate_radps", where, db.standard_stop_rate),
        standard_pull_de=_num(b, "standard_pull_de_deg", where, db.standard_pull_de / DEG) * DEG,
        report_neutral_delay_s=_num(b, "report_neutral_delay_s", where, db.report_neutral_delay_s),
        report_trim_speed_mps=_num(b, "report_trim_speed_kt", where, db.report_trim_speed_mps / KT) * KT,
        t_max_s=_num(b, "t_max_s", where, db.t_max_s))
    robust = _robust(cfg.get("robust"), where, path) if "robust" in cfg else None
    try:
        return _problem(cfg, where, path, aircraft, init, term, pl, limits, rates, c, opts, bo, robust)
    except (ControlLimitError, ProblemFileError) as exc:
        raise ProblemFileError(f"{where}: {exc}") from None


def _robust(r, where, path):
    """[robust] of a problem file; the uncertainty model path is relative to the problem file's folder
    unless it exists relative to the working directory."""
    d = RobustOptions()
    k = r.get("scenarios", d.scenarios)
    seed = r.get("seed", d.seed)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ProblemFileError(f"{where}: [robust] seed must be an integer, got {seed!r}")
    model = str(r.get("uncertainty_model", d.uncertainty_model))
    if not Path(model).is_file() and (path.parent / model).is_file():
        model = str(path.parent / model)
    try:
        return RobustOptions(scenarios=k, objective=str(r.get("objective", d.objective)), uncertainty_model=model,
                             sigma_scale=_num(r, "sigma_scale", where, d.sigma_scale), seed=seed)
    except ProblemFileError as exc:
        raise ProblemFileError(f"{where}: {exc}") from None


def _problem(cfg, where, path, aircraft, init, term, pl, limits, rates, c, opts, bo, robust=None):
    tm, w = cfg.get("time", {}), cfg.get("weights", {})
    dflt = RecoveryProblem.__dataclass_fields__
    return RecoveryProblem(
        aircraft=aircraft, initial=init, objective=str(cfg.get("objective", "min_altitude_loss")),
        control_rate_weight=_num(w, "control_rate", where, dflt["control_rate_weight"].default),
        time_weight=_num(w, "time", where, dflt["time_weight"].default),
        terminal=term, path=pl, T_min_s=_num(tm, "T_min_s", where, 2.0), T_max_s=_num(tm, "T_max_s", where, 30.0),
        thrust=str(cfg.get("thrust", "fixed")), limits=limits or None, rate_limits=rates or None,
        thrust_rate_Nps=_num(c, "thrust_rate_Nps", where, 3000.0), options=opts, baselines=bo,
        name=str(cfg.get("name", path.stem)), robust=robust)
