"""Uncertainty model of the table node values: smooth Gaussian random fields over (alpha, Omega*).

Declared in a TOML file (``problems/uncertainty_default.toml``): per table ('base', 'aileron',
'damping') and per coefficient a 1-sigma ``sigma`` (coefficient units) and correlation lengths
``corr_alpha_deg`` and ``corr_omega_star``. Each block of a table (one (de, dr, beta) base block,
one da increment block) gets an independent field per coefficient with the squared-exponential
covariance

    cov(v_ij, v_kl) = sigma^2 exp(-(alpha_i - alpha_k)^2 / (2 L_a^2) - (W_j - W_l)^2 / (2 L_W^2))

(separable: K = K_alpha (x) K_Omega). The aileron increment at da = 0 is zero by definition and is
never perturbed. Fields are independent between blocks, including the beta > 0 base blocks that the
processing maps from beta < 0 by spin symmetry (a simplification: their errors are in fact those of
the mirrored block). With ``[aileron] use_pair_spread = true`` the aileron sigma of each coefficient is
at least the spread between aileron pairs that the processing measured (processing_report.json).
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ProblemFileError
from ..units import DEG

TABLES = ("base", "aileron", "damping")
FIELD_KEYS = ("sigma", "corr_alpha_deg", "corr_omega_star")


class UncertaintyModelError(ProblemFileError):
    """An uncertainty model file is malformed (names the file, the entry and what to write)."""


@dataclass(frozen=True)
class FieldSpec:
    sigma: float           #: 1-sigma, coefficient units
    corr_alpha: float      #: rad
    corr_omega_star: float


@dataclass(frozen=True)
class UncertaintyModel:
    """Field specifications per (table, coefficient); ``source`` is the file it came from."""

    fields: dict           #: (table, coefficient) -> FieldSpec
    source: str = ""
    pair_spread_used: dict = None  #: coefficient -> measured aileron pair spread applied

    def scaled(self, factor):
        """The same model with every sigma multiplied by ``factor``."""
        return UncertaintyModel({k: FieldSpec(f.sigma * factor, f.corr_alpha, f.corr_omega_star)
                                 for k, f in self.fields.items()}, self.source, self.pair_spread_used)


def _fail(path, what, hint):
    raise UncertaintyModelError(f"{path}: {what} ({hint})")


def load_uncertainty_model(path, tables, pair_spread=None) -> UncertaintyModel:
    """Read and validate an uncertainty model file against the aircraft's ``ParametricTables``.

    Every coefficient of every table must be declared. ``pair_spread`` (coefficient -> spread)
    overrides the processing report's when given.
    """
    path = Path(path)
    if not path.is_file():
        _fail(path, "file not found", "give a TOML file like problems/uncertainty_default.toml")
    try:
        cfg = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        _fail(path, f"not valid TOML: {exc}", "check the syntax")
    unknown = [k for k in cfg if k not in TABLES]
    if unknown:
        _fail(path, f"unknown section(s) {unknown}", f"sections are {list(TABLES)}")
    fields = {}
    for table in TABLES:
        sec = cfg.get(table)
        if not isinstance(sec, dict):
            _fail(path, f"missing section [{table}]", f"declare each coefficient of the {table} table")
        names = tables.layouts[table].outputs
        extra = [k for k in sec if k not in names and k != "use_pair_spread"]
        if extra:
            _fail(path, f"[{table}] has unknown coefficient(s) {extra}", f"the table's coefficients are {list(names)}")
        for c in names:
            spec = sec.get(c)
            if not isinstance(spec, dict):
                _fail(path, f"[{table}] {c} is missing or not a table",
                      f"write {c} = {{ sigma = 0.005, corr_alpha_deg = 10.0, corr_omega_star = 0.2 }}")
            bad = [k for k in spec if k not in FIELD_KEYS]
            missing = [k for k in FIELD_KEYS if k not in spec]
            if bad or missing:
                _fail(path, f"[{table}] {c}: unknown key(s) {bad}, missing {missing}", f"keys are {list(FIELD_KEYS)}")
            for k in FIELD_KEYS:
                v = spec[k]
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
                    _fail(path, f"[{table}] {c}.{k} = {v!r} is not a number", "write a finite number")
                if v < 0 or (k != "sigma" and v == 0):
                    _fail(path, f"[{table}] {c}.{k} = {v!r} must be {'>= 0' if k == 'sigma' else '> 0'}",
                          "sigma is a 1-sigma; correlation lengths are positive")
            fields[(table, c)] = FieldSpec(float(spec["sigma"]), float(spec["corr_alpha_deg"]) * DEG,
                                           float(spec["corr_omega_star"]))
    used = None
    use = cfg["aileron"].get("use_pair_spread", False)
    if not isinstance(use, bool):
        _fail(path, f"[aileron] use_pair_spread = {use!r}", "write true or false")
    if use:
        spread = pair_spread if pair_spread is not None else measured_pair_spread(tables.database.source)
        used = {}
        for c in tables.layouts["aileron"].outputs:
            f = fields[("aileron", c)]
            used[c] = float(spread.get(c, 0.0))
            fields[("aileron", c)] = FieldSpec(max(f.sigma, used[c]), f.corr_alpha, f.corr_omega_star)
    return UncertaintyModel(fields, str(path), used)


def measured_pair_spread(database_folder):
    """Largest spread between aileron pairs per coefficient, from the processing report (or {})."""
    p = Path(database_folder) / "processing_report.json"
    if not p.is_file():
        return {}
    rep = json.loads(p.read_text()).get("aileron_pair_spread_max_abs", {})
    out = {}
    for per in rep.values():
        for c, v in per.items():
            out[c] = max(out.get(c, 0.0), float(v))
    return out


def _kernel(x, length):
    d = np.subtract.outer(x, x)
    return np.exp(-0.5 * (d / length) ** 2)


def _chol(K):
    return np.linalg.cholesky(K + 1e-10 * np.eye(len(K)))


class FieldSampler:
    """Draws of perturbed node values and first-order variances for one uncertainty model."""

    def __init__(self, umodel, tables):
        self.umodel, self.tables = umodel, tables
        self.factors = {}  # (table, coef) -> (L_alpha, L_omega, K_alpha, K_omega)
        for (table, c), f in umodel.fields.items():
            lay = tables.layouts[table]
            Ka = _kernel(lay.breakpoints[-2], f.corr_alpha)
            Kw = _kernel(lay.breakpoints[-1], f.corr_omega_star)
            self.factors[(table, c)] = (_chol(Ka), _chol(Kw), Ka, Kw)

    def _perturbed_blocks(self, table):
        """Boolean array over the leading (block) axes: True where nodes are data (perturbed)."""
        lay = self.tables.layouts[table]
        lead = tuple(len(b) for b in lay.breakpoints[:-2])
        mask = np.ones(lead, bool)
        if table == "aileron":
            mask[np.abs(lay.breakpoints[0]) < 1e-12] = False
        return mask

    def draw(self, rng):
        """One set of perturbed node values: dict table -> array (node_shape)."""
        out = {}
        for table in TABLES:
            lay = self.tables.layouts[table]
            vals = self.tables.nominal_values[table].copy()
            mask = self._perturbed_blocks(table)
            for k, c in enumerate(lay.outputs):
                f = self.umodel.fields[(table, c)]
                if f.sigma == 0:
                    continue
                La, Lw, _, _ = self.factors[(table, c)]
                for blk in zip(*np.nonzero(mask)) if mask.ndim else [()]:
                    Z = rng.standard_normal((La.shape[0], Lw.shape[0]))
                    vals[blk + (Ellipsis, k)] += f.sigma * (La @ Z @ Lw.T)
            out[table] = vals
        return out

    def first_order_variance(self, derivs):
        """Variance of a quantity from its node-value derivatives (dict table -> node_shape array)."""
        var = 0.0
        for table in TABLES:
            lay = self.tables.layouts[table]
            mask = self._perturbed_blocks(table)
            for k, c in enumerate(lay.outputs):
                f = self.umodel.fields[(table, c)]
                _, _, Ka, Kw = self.factors[(table, c)]
                for blk in zip(*np.nonzero(mask)) if mask.ndim else [()]:
                    G = derivs[table][blk + (Ellipsis, k)]
                    var += f.sigma ** 2 * float(np.sum(G * (Ka @ G @ Kw)))
        return var
