"""Import NASA's Generic Transport Model (AirSTAR T2, 5.5 % scale) aero data base.

``import_gtm(mat_path, out_dir)`` converts NASA's ``T2_polynomial_aerodatabase.mat`` (public
repository nasa/GTM_DesignSim, NASA Open Source Agreement 1.3) into a spin_ocp aircraft folder:
``aircraft.toml``, a processed data base ``processed/`` (the table format of
:mod:`spin_ocp.aerodata.tables`), ``NOSA_NOTICE.md``, ``CHANGELOG.md`` (NOSA section 3C) and
``metadata.toml`` (provenance). The .mat and any converted copy are NASA's, under NOSA 1.3:
they never go into the spin_ocp repository (the importer refuses an output folder inside it).

Mapping onto the rotary-balance model (report eq. 6), all in GTM's body axes (x fwd, y right,
z down, the same as spin_ocp's), GTM tables read by multilinear interpolation on their own axes:

    base(de, dr, beta, alpha, W*) = C6_bas(alpha, beta) + dC6_w(alpha, W*, beta)
                                    + dC3_ele(alpha, beta, stab = 0, elev = de)   (CX CZ Cm only)
                                    + dC6_rud(alpha, beta, dr)
    dr > 0 (not in GTM): dC6_rud(alpha, beta, dr) = M dC6_rud(alpha, -beta, -dr),
                         M = diag(1, -1, 1, -1, 1, -1) (spin symmetry, report eqs. 3-4)
    aileron(da, alpha, W*) = dC6_ail(alpha, 0, da) + M dC6_ail(alpha, 0, -da)
                             (right aileron at +da plus the mirrored left aileron at -da; beta = 0)
    damping: Clp, Cnp from dC3_p; Clr, Cnr from dC3_r; Cmq from dC3_q, each the slope at zero
             rate (central difference over the innermost breakpoints), tiled over W*, held
             beyond the table's last alpha.
    all moments transferred from GTM's reference (25 % MAC) to the c.g. (21.99 % MAC).

See ``docs/gtm.md`` for every decision and what is approximated.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SpinOcpError, TableError
from ..units import DEG, FT, FT2, KT, LB, SLUG_FT2

# --------------------------------------------------------------------------------------------
# Data transcribed from NASA's files (values only, no code). Users have only the .mat, so the
# geometry and mass properties travel with the importer.
# Source: nasa/GTM_DesignSim gtm_design/config/AC_baseparams_T2.m @ SOURCE_COMMIT (as in
# /work/shared/data/gtm_t2/gtm_T2_reference_properties.json of the spin_ocp project).
# --------------------------------------------------------------------------------------------
SOURCE_REPOSITORY = "https://github.com/nasa/GTM_DesignSim"
SOURCE_COMMIT = "9717143270144aca1f5d38d7c24c0fce678d1589"
SOURCE_PATH = "gtm_design/config/T2_polynomial_aerodatabase.mat"
KNOWN_SHA256 = "7f34845a54bcecdd788f91226b6be6b386612b3cb691a42538854b4c49466f5c"
LICENCE = "NASA Open Source Agreement (NOSA) version 1.3"
NASA_NOTICE = ("Copyright 2009 United States Government as represented by the Administrator of the "
               "National Aeronautics and Space Administration. No copyright is claimed in the United "
               "States under Title 17, U.S. Code. All Other Rights Reserved.")

#: reference properties (ft, lb, slug ft^2), AC_baseparams_T2.m: full fuel (12 lb), gear up,
#: inertias about the full-fuel c.g.; Ixx "not measured, held over"; products of inertia from
#: Pro-E, listed there as the negative of Pro-E's tensor entries, i.e. as the products
#: Ixz = int(x z dm) of a tensor [[Ixx, -Ixy, -Ixz], ...] -- spin_ocp's own convention.
REFERENCE = {
    "S_ft2": 5.9018, "cbar_ft": 0.9153, "b_ft": 6.8488, "gross_weight_lb": 57.75,
    "Ixx_slugft2": 1.221, "Iyy_slugft2": 4.655, "Izz_slugft2": 5.587,
    "Ixz_slugft2": 0.274, "Ixy_slugft2": 0.006, "Iyz_slugft2": 0.0,
    "xcg_mac": 0.2199, "xref_mac": 0.25,           # c.g. and aero moment reference, fraction of MAC
    "zcg_ft": -0.9761, "zref_ft": -0.9401,         # their z in NASA's aircraft reference system (z down)
    "ycg_ft": -0.1416 / 12,                        # lateral c.g. offset (neglected, see docs/gtm.md)
    "vs1g_kt": {"flaps0": 51.6, "flaps15": 46.1, "flaps30": 40.6},
}
#: NASA's piloted steady-spin trim target (GTM DesignSim spin example; 4000 ft start altitude)
SPIN_TARGET = {"speed_kt_eas": 70.66, "alpha_deg": 21.34, "beta_deg": -1.33,
               "p_rps": -6.61, "q_rps": 0.827, "r_rps": -2.58, "altitude_ft": 4000.0}
#: not in NASA's parameter file: spin_ocp estimates (marked as such in aircraft.toml)
ESTIMATES = {"thrust_max_N": 2 * 60.0, "rate_dps": 150.0, "n_max": 4.0, "n_min": -2.0, "Vne_kt": 120.0}

#: tables the importer needs, their axis fields (in the order of the data's dimensions) and
#: number of outputs (last dimension)
REQUIRED = {
    "C6_bas": (("alpha", "beta"), ("CX", "CY", "CZ", "Cl", "Cm", "Cn")),
    "dC6_w": (("alpha", "what", "beta"), ("CX", "CY", "CZ", "Cl", "Cm", "Cn")),
    "dC3_ele": (("alpha", "beta", "stab", "elev"), ("CX", "CZ", "Cm")),
    "dC6_rud": (("alpha", "beta", "rud"), ("CX", "CY", "CZ", "Cl", "Cm", "Cn")),
    "dC6_ail": (("alpha", "beta", "ail"), ("CX", "CY", "CZ", "Cl", "Cm", "Cn")),
    "dC3_p": (("alpha", "phat"), ("CY", "Cl", "Cn")),
    "dC3_q": (("alpha", "qhat"), ("CX", "CZ", "Cm")),
    "dC3_r": (("alpha", "rhat"), ("CY", "Cl", "Cn")),
}
ANGLE_AXES = ("alpha", "beta", "stab", "elev", "rud", "ail")  # degrees in the .mat
#: spin-symmetry signs of (CX CY CZ Cl Cm Cn): lateral coefficients odd
MIRROR = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])

#: default sampling grid of the processed data base (degrees; omega_star = GTM's 9 'what' values).
#: Every value is a breakpoint of the GTM tables it samples, so the data base holds GTM's own
#: numbers at its nodes; alpha is the union of the breakpoints in the common range 0..85 deg.
DEFAULT_GRID = {
    "de": (-30.0, -20.0, -10.0, 0.0, 10.0, 20.0),
    "dr": (-45.0, -30.0, -10.0, 0.0, 10.0, 30.0, 45.0),
    "da": (-30.0, -20.0, -10.0, 0.0, 10.0, 20.0, 30.0),
    "beta": (-45.0, -30.0, -20.0, -15.0, -12.0, -8.0, -4.0, 0.0, 4.0, 8.0, 12.0, 15.0, 20.0, 30.0, 45.0),
}


class GtmChecksumWarning(UserWarning):
    """The .mat is not byte-identical to the file the importer was checked against."""


def reference_geometry():
    """Geometry (SI) and c.g. / moment-reference offsets from :data:`REFERENCE`."""
    r = REFERENCE
    cbar, b = r["cbar_ft"] * FT, r["b_ft"] * FT
    # position of GTM's moment reference relative to the c.g., body axes (x fwd, z down), m
    dx = -(r["xref_mac"] - r["xcg_mac"]) * cbar       # reference is aft of the c.g.: dx < 0
    dz = (r["zref_ft"] - r["zcg_ft"]) * FT            # reference is below the c.g.: dz > 0
    return {"S": r["S_ft2"] * FT2, "cbar": cbar, "b": b, "dx": dx, "dz": dz}


def transfer_to_cg(C, geom=None):
    """Moments of (..., 6) coefficients (CX CY CZ Cl Cm Cn) from GTM's reference to the c.g.

    M_cg = M_ref + r x F with r = (dx, 0, dz) the reference point seen from the c.g.:
    Cl += -(dz/b) CY,  Cm += (dz/cbar) CX - (dx/cbar) CZ,  Cn += (dx/b) CY.
    """
    g = geom or reference_geometry()
    C = np.array(C, float, copy=True)
    cx, cy, cz = C[..., 0].copy(), C[..., 1].copy(), C[..., 2].copy()
    C[..., 3] += -(g["dz"] / g["b"]) * cy
    C[..., 4] += (g["dz"] / g["cbar"]) * cx - (g["dx"] / g["cbar"]) * cz
    C[..., 5] += (g["dx"] / g["b"]) * cy
    return C


def sha256_of(path):
    """sha256 hex digest of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@dataclass(frozen=True)
class GtmTable:
    """One GTM table: axis names, axis values (degrees for angles, rate ratios), data (..., m)."""

    name: str
    axes: tuple
    breakpoints: tuple
    data: np.ndarray
    outputs: tuple

    def __call__(self, **point):
        """Multilinear value at ``point`` (axis name -> value, GTM units); returns (m,) or (n, m)."""
        from scipy.interpolate import RegularGridInterpolator

        rgi = RegularGridInterpolator(self.breakpoints, self.data, method="linear", bounds_error=True)
        pts = np.broadcast_arrays(*[np.asarray(point[a], float) for a in self.axes])
        shape = pts[0].shape
        out = rgi(np.stack([p.ravel() for p in pts], axis=-1))
        return out.reshape(*shape, self.data.shape[-1])


@dataclass(frozen=True)
class GtmData:
    """The validated GTM tables the importer uses, with the file's provenance."""

    path: str
    sha256: str
    version: str
    tables: dict

    def __getitem__(self, name):
        return self.tables[name]


def read_gtm_mat(mat_path) -> GtmData:
    """Load and validate NASA's .mat; :class:`TableError` naming the file and the problem.

    Warns (:class:`GtmChecksumWarning`) when the file's sha256 differs from NASA's published
    file (checked after validation, so a broken file errors without a warning first).
    """
    from scipy.io import loadmat

    path = Path(mat_path)
    what = "GTM aero data base"
    hint = f"get {SOURCE_PATH} from {SOURCE_REPOSITORY} (commit {SOURCE_COMMIT[:10]})"
    if not path.is_file():
        raise TableError(path, what, "file not found", hint)
    try:
        mat = loadmat(str(path), squeeze_me=True, struct_as_record=False)
    except Exception as exc:  # scipy raises ValueError, TypeError, OSError, zlib.error, ... here
        raise TableError(path, what, f"not a readable MATLAB 5 .mat file ({type(exc).__name__}: {exc})",
                         "the file may be truncated or not a .mat; " + hint) from None
    tables = {}
    for name, (axes, outputs) in REQUIRED.items():
        if name not in mat:
            raise TableError(path, name, f"missing table '{name}' (the file holds "
                             f"{sorted(k for k in mat if not k.startswith('__'))})", hint)
        s = mat[name]
        fields = getattr(s, "_fieldnames", None)
        if fields is None or "data" not in fields or any(a not in fields for a in axes):
            raise TableError(path, name, f"expected a struct with fields {['data', *axes]}, got "
                             f"{fields if fields is not None else type(s).__name__}", hint)
        try:
            data = np.asarray(s.data, dtype=float)
            bps = tuple(np.atleast_1d(np.asarray(getattr(s, a), dtype=float)) for a in axes)
        except (TypeError, ValueError) as exc:
            raise TableError(path, name, f"non-numeric data or axis ({exc})", hint) from None
        want = tuple(len(b) for b in bps) + (len(outputs),)
        if data.shape != want:
            raise TableError(path, name, f"wrong shape: data {data.shape}, axes {list(axes)} and "
                             f"{len(outputs)} outputs give {want}", hint)
        for a, b in zip(axes, bps):
            if len(b) < 2 or np.any(np.diff(b) <= 0):
                raise TableError(path, name, f"axis '{a}' is not strictly increasing ({b})", hint)
        if not np.all(np.isfinite(data)):
            raise TableError(path, name, "non-finite values in 'data'", hint)
        tables[name] = GtmTable(name, axes, bps, data, outputs)
    sha = sha256_of(path)
    if sha != KNOWN_SHA256:
        warnings.warn(f"{path}: sha256 {sha} differs from NASA's published file ({KNOWN_SHA256}); "
                      "importing anyway. Check you have the unmodified file from " + SOURCE_REPOSITORY,
                      GtmChecksumWarning, stacklevel=2)
    version = str(mat.get("ver", ""))
    return GtmData(str(path), sha, version, tables)


# ------------------------------------------------------------------------------------------
# GTM coefficients in spin_ocp's conventions (before the moment transfer)
# ------------------------------------------------------------------------------------------
def rudder_increment(gtm, alpha_deg, beta_deg, dr_deg):
    """dC6_rud (6 outputs) at any rudder sign; dr > 0 by spin symmetry of the dr < 0 table.

    GTM and spin_ocp share the rudder sign (positive trailing edge left = to port).
    """
    dr = np.asarray(dr_deg, float)
    a, b = np.broadcast_arrays(np.asarray(alpha_deg, float), np.asarray(beta_deg, float))
    a, b, dr = np.broadcast_arrays(a, b, dr)
    neg = gtm["dC6_rud"](alpha=a, beta=np.where(dr > 0, -b, b), rud=-np.abs(dr))
    return np.where((dr > 0)[..., None], neg * MIRROR, neg)


def aileron_increment(gtm, alpha_deg, da_deg, beta_deg=0.0):
    """spin_ocp aileron increment: right aileron at +da plus the mirrored left aileron at -da.

    spin_ocp's da > 0 is right aileron trailing edge down, left up (GTM's right-aileron sign).
    The left aileron at deflection -da is the mirror image of the right one at -da, at -beta.
    """
    right = gtm["dC6_ail"](alpha=alpha_deg, beta=beta_deg, ail=da_deg)
    left = gtm["dC6_ail"](alpha=alpha_deg, beta=-np.asarray(beta_deg, float), ail=-np.asarray(da_deg, float))
    return right + MIRROR * left


def base_coefficients(gtm, de_deg, dr_deg, beta_deg, alpha_deg, omega_star):
    """GTM's (CX ... Cn) of the base model at the moment reference (25 % MAC)."""
    a, b, w, de, dr = np.broadcast_arrays(*[np.asarray(v, float) for v in
                                            (alpha_deg, beta_deg, omega_star, de_deg, dr_deg)])
    C = gtm["C6_bas"](alpha=a, beta=b) + gtm["dC6_w"](alpha=a, what=w, beta=b)
    ele = gtm["dC3_ele"](alpha=a, beta=b, stab=np.zeros_like(a), elev=de)
    C[..., [0, 2, 4]] += ele
    return C + rudder_increment(gtm, a, b, dr)


def slope_at_zero(table, alpha_deg):
    """d(outputs)/d(rate) at rate 0 by central difference over the innermost breakpoints.

    Returns (slopes (n_alpha, m), alpha clamped into the table's range): beyond the table's last
    alpha the value at the last alpha is held.
    """
    rate = table.breakpoints[1]
    i0 = int(np.argmin(np.abs(rate)))
    if abs(rate[i0]) > 1e-12 or i0 == 0 or i0 == len(rate) - 1:
        raise TableError(table.name, table.name, "rate axis has no interior zero breakpoint")
    a = np.clip(np.asarray(alpha_deg, float), table.breakpoints[0][0], table.breakpoints[0][-1])
    hi = table(alpha=a, **{table.axes[1]: np.full_like(a, rate[i0 + 1])})
    lo = table(alpha=a, **{table.axes[1]: np.full_like(a, rate[i0 - 1])})
    return (hi - lo) / (rate[i0 + 1] - rate[i0 - 1])


def damping_derivatives(gtm, alpha_deg, geom=None):
    """Damping matrix entries about the c.g. at each alpha: dict name -> (n_alpha,) array.

    Forced-oscillation tables give increments dC(alpha, rate); their slope at zero rate is the
    derivative. Moments of the rate-induced forces are transferred to the c.g.; the forces
    themselves are dropped (the model takes the net disturbance force as zero).
    """
    g = geom or reference_geometry()
    p = slope_at_zero(gtm["dC3_p"], alpha_deg)   # CYp, Clp, Cnp
    r = slope_at_zero(gtm["dC3_r"], alpha_deg)   # CYr, Clr, Cnr
    q = slope_at_zero(gtm["dC3_q"], alpha_deg)   # CXq, CZq, Cmq
    zero = np.zeros(len(np.atleast_1d(alpha_deg)))
    return {
        "Clp": p[:, 1] - (g["dz"] / g["b"]) * p[:, 0],
        "Clq": zero, "Clr": r[:, 1] - (g["dz"] / g["b"]) * r[:, 0],
        "Cmp": zero, "Cmq": q[:, 2] + (g["dz"] / g["cbar"]) * q[:, 0] - (g["dx"] / g["cbar"]) * q[:, 1],
        "Cmr": zero,
        "Cnp": p[:, 2] + (g["dx"] / g["b"]) * p[:, 0], "Cnq": zero,
        "Cnr": r[:, 2] + (g["dx"] / g["b"]) * r[:, 0],
    }


def default_alpha_grid(gtm):
    """Union of the alpha breakpoints of the sampled tables inside their common range (deg)."""
    names = ("C6_bas", "dC6_w", "dC3_ele", "dC6_rud", "dC6_ail")
    lo = max(gtm[n].breakpoints[0][0] for n in names)
    hi = min(gtm[n].breakpoints[0][-1] for n in names)
    allb = np.unique(np.concatenate([gtm[n].breakpoints[0] for n in names]))
    return allb[(allb >= lo) & (allb <= hi)]


def build_database(gtm, grid=None):
    """The processed :class:`~spin_ocp.aerodata.database.AeroDatabase` (SI, moments at the c.g.)."""
    from ..aerodata.database import AeroDatabase

    grid = {**DEFAULT_GRID, **(grid or {})}
    alpha = np.asarray(grid.get("alpha", default_alpha_grid(gtm)), float)
    om = np.asarray(grid.get("omega_star", gtm["dC6_w"].breakpoints[1]), float)
    de, dr, beta, da = (np.asarray(grid[k], float) for k in ("de", "dr", "beta", "da"))
    if not np.any(np.abs(da) < 1e-12):
        raise SpinOcpError("GTM import grid: 'da' needs a 0 breakpoint (the all-zero aileron block)")
    g = reference_geometry()
    E, R, B, A, W = np.meshgrid(de, dr, beta, alpha, om, indexing="ij")
    base = transfer_to_cg(base_coefficients(gtm, E, R, B, A, W), g)
    D, A2, W2 = np.meshgrid(da, alpha, om, indexing="ij")
    ail = transfer_to_cg(aileron_increment(gtm, A2, D), g)
    ail[np.abs(da) < 1e-12] = 0.0
    damp = damping_derivatives(gtm, alpha, g)
    from ..aerodata.tables import DAMPING_FULL

    damping = np.stack([np.repeat(damp[n][:, None], len(om), axis=1) for n in DAMPING_FULL], axis=-1)
    return AeroDatabase((de * DEG, dr * DEG, beta * DEG, alpha * DEG, om), base,
                        (da * DEG, alpha * DEG, om), ail, (alpha * DEG, om), damping, True,
                        source="NASA GTM T2 polynomial aero data base (import_gtm)")


# ------------------------------------------------------------------------------------------
# Output files
# ------------------------------------------------------------------------------------------
OUTPUT_NAMES = ("aircraft.toml", "metadata.toml", "NOSA_NOTICE.md", "CHANGELOG.md", "processed")


def _repository_root():
    """The spin_ocp source tree this module runs from, if it is a checkout (else None)."""
    root = Path(__file__).resolve().parents[2]
    return root if (root / "pyproject.toml").exists() and (root / "spin_ocp").is_dir() else None


def _toml_str(s):
    return json.dumps(str(s))  # a JSON string is a valid TOML basic string


def _aircraft_toml(grid):
    r, e = REFERENCE, ESTIMATES
    mass = r["gross_weight_lb"] * LB
    I = {k: r[f"{k}_slugft2"] * SLUG_FT2 for k in ("Ixx", "Iyy", "Izz", "Ixz")}
    lim = {k: (min(grid[k]), max(grid[k])) for k in ("de", "dr", "da")}
    return f"""# NASA Generic Transport Model, AirSTAR T2 (5.5 % dynamically scaled twin-jet transport).
# Aerodynamic tables converted by spin_ocp's GTM importer from NASA's
# T2_polynomial_aerodatabase.mat ({LICENCE}; see NOSA_NOTICE.md and CHANGELOG.md).
# Geometry, weight and inertias: gtm_design/config/AC_baseparams_T2.m of {SOURCE_REPOSITORY}
# @ {SOURCE_COMMIT}, converted to SI (ft, lb, slug ft^2 -> m, kg, kg m^2).
# Inertias: full fuel (12 lb), gear up, about the full-fuel c.g. (21.99 % MAC); Ixx 'not measured,
# held over'; Ixz = +0.274 slug ft^2 is a product of inertia int(xz dm) of the tensor
# [[Ixx, 0, -Ixz], [0, Iyy, 0], [-Ixz, 0, Izz]] (spin_ocp's convention; NASA lists the negative of
# Pro-E's tensor entries); Ixy = 0.006 slug ft^2 is neglected (spin_ocp has no Ixy).
# Control limits: the ranges of the converted tables. Thrust, rate limits and envelope are
# spin_ocp ESTIMATES (not in NASA's parameter file).
name = "gtm_t2"
title = "NASA GTM T2 (AirSTAR 5.5 %), NASA polynomial aero data base"
synthetic = false
provenance = {_toml_str(f"NASA GTM_DesignSim T2_polynomial_aerodatabase.mat ({LICENCE}), converted by spin_ocp.importers.gtm")}

[geometry]
S_m2 = {r['S_ft2'] * FT2!r}
b_m = {r['b_ft'] * FT!r}
cbar_m = {r['cbar_ft'] * FT!r}

[mass]
mass_kg = {mass!r}   # {r['gross_weight_lb']} lb
Ixx_kgm2 = {I['Ixx']!r}
Iyy_kgm2 = {I['Iyy']!r}
Izz_kgm2 = {I['Izz']!r}
Ixz_kgm2 = {I['Ixz']!r}
xcg_cbar = {r['xcg_mac']!r}

[controls]
de_deg = [{lim['de'][0]!r}, {lim['de'][1]!r}]   # GTM elevator table range (stabiliser at 0)
dr_deg = [{lim['dr'][0]!r}, {lim['dr'][1]!r}]   # GTM rudder table (-45..0) and its mirror image
da_deg = [{lim['da'][0]!r}, {lim['da'][1]!r}]   # GTM aileron table range
de_rate_dps = {e['rate_dps']!r}   # ESTIMATE
dr_rate_dps = {e['rate_dps']!r}   # ESTIMATE
da_rate_dps = {e['rate_dps']!r}   # ESTIMATE

[thrust]
max_N = {e['thrust_max_N']!r}   # ESTIMATE (two small turbines), not from NASA's files

[envelope]
n_max = {e['n_max']!r}   # ESTIMATE
n_min = {e['n_min']!r}   # ESTIMATE
Vne_mps = {e['Vne_kt'] * KT!r}   # ESTIMATE, {e['Vne_kt']} kt

[aero]
database = "processed"
damping = "full"
"""


def _notice_md(sha):
    return f"""# NASA Open Source Agreement notice

The aerodynamic tables in `processed/` are a converted (modified) copy of NASA's
`{SOURCE_PATH}` from {SOURCE_REPOSITORY} (commit `{SOURCE_COMMIT}`,
source file sha256 `{sha}`), distributed under the **{LICENCE}**.
The changes are listed in `CHANGELOG.md` (NOSA section 3C).

NASA's notice:

> {NASA_NOTICE}

The full agreement is `NOSA_1.3_LicenseAgreement_GTM_DesignSim.pdf` in NASA's repository
({SOURCE_REPOSITORY}); any redistribution of this folder must carry the agreement, this notice
and the change log. This folder was generated by spin_ocp's importer on the user's machine; the
spin_ocp project does not distribute it.
"""


def _changelog_md(gtm, grid, alpha):
    g = reference_geometry()
    d = REFERENCE
    fmt = lambda v: ", ".join(f"{x:g}" for x in v)  # noqa: E731
    return f"""# Change log (NOSA 1.3 section 3C)

Modified work: spin_ocp processed data base (CSV tables) derived from NASA's
`{SOURCE_PATH}` ({gtm.version!r}, sha256 `{gtm.sha256}`) by `spin_ocp.importers.gtm.import_gtm`.
What was changed relative to NASA's file:

1. **Sampled and combined tables.** NASA's tables were evaluated by multilinear interpolation on
   their own axes and summed into spin_ocp's rotary-balance form (Hill & Martin 1990, eq. 6):
   base(de, dr, beta, alpha, Omega*) = C6_bas(alpha, beta) + dC6_w(alpha, what = Omega*, beta)
   + dC3_ele(alpha, beta, stab = 0, elev = de) (CX, CZ, Cm only) + dC6_rud(alpha, beta, rud = dr).
   Grid (deg): de = {fmt(grid['de'])}; dr = {fmt(grid['dr'])}; beta = {fmt(grid['beta'])};
   alpha = {fmt(alpha)}; Omega* = {fmt(gtm['dC6_w'].breakpoints[1])} (NASA's 'what').
2. **Rudder mirrored.** NASA's rudder table covers only dr <= 0 (-45..0 deg). The dr > 0 blocks were
   generated by spin symmetry: dC(alpha, beta, dr) = M dC(alpha, -beta, -dr), M = diag(1, -1, 1, -1, 1, -1)
   on (CX, CY, CZ, Cl, Cm, Cn). Rudder sign unchanged (positive trailing edge left in both).
3. **Ailerons combined.** NASA's aileron table is for the right aileron only. spin_ocp's da (positive
   right aileron trailing edge down, left up) = right aileron at +da plus the mirror image of the
   right aileron at -da (the left aileron): dC(da) = dC6_ail(alpha, 0, da) + M dC6_ail(alpha, 0, -da),
   taken at beta = 0 (spin_ocp's aileron increments depend on (da, alpha, Omega*) only).
   Grid da (deg) = {fmt(grid['da'])}.
4. **Damping derivatives.** Forced-oscillation increments dC3_p, dC3_r, dC3_q were turned into
   derivatives by the slope at zero rate (central difference over the innermost rate breakpoints):
   Clp, Cnp (dC3_p); Clr, Cnr (dC3_r); Cmq (dC3_q); Clq = Cmp = Cmr = Cnq = 0. The rate-induced
   forces (CY_p, CY_r, CX_q, CZ_q) are dropped (only their moments about the c.g. are kept). No
   Omega* dependence in NASA's data: tiled over Omega*. Beyond each table's last alpha
   (dC3_q 50 deg, dC3_r 60 deg) the last value is held. The tables' small values at zero rate
   (|CY| <= 0.021, |Cm| <= 0.038, |Cl|, |Cn| <= 0.0012 over alpha 0..50 deg; fit residue) are
   dropped. The tables are not linear in the rate at every alpha: the slope at zero differs
   from the full-range secant by up to 0.31 (Clp), 0.65 (Cnr), 11.6 (Cmq).
5. **Moment reference moved** from NASA's 25 % MAC (z = {d['zref_ft']} ft) to the c.g. at 21.99 % MAC
   (z = {d['zcg_ft']} ft) in body axes: with the reference at (dx, dz) = ({g['dx']:.5f}, {g['dz']:.5f}) m
   from the c.g., Cl += -(dz/b) CY, Cm += (dz/cbar) CX - (dx/cbar) CZ, Cn += (dx/b) CY.
   The lateral c.g. offset ({d['ycg_ft'] * 12:.4f} in) is neglected.
6. **Units.** Angles written in degrees in the CSV files (read as radians by spin_ocp); geometry,
   mass and inertias converted from ft, lb, slug ft^2 to m, kg, kg m^2 (aircraft.toml).
7. **Left out:** stabiliser (held at 0), spoilers, flaps (0), landing gear (up), dC3_sym (all zero),
   damage cases. Control effects are not coupled with Omega* (neither in NASA's tables).
"""


def _metadata_toml(gtm, mat_path):
    return "\n".join([
        'aircraft = "gtm_t2"',
        "synthetic = false",
        f"statement = {_toml_str('Converted NASA GTM T2 polynomial aero data base (a smoothed fit of NASA wind-tunnel data). NASA data under NOSA 1.3, not spin_ocp licence.')}",
        f"licence = {_toml_str(LICENCE)}",
        f"notice = {_toml_str(NASA_NOTICE)}",
        f"source_repository = {_toml_str(SOURCE_REPOSITORY)}",
        f"source_commit = {_toml_str(SOURCE_COMMIT)}",
        f"source_path = {_toml_str(SOURCE_PATH)}",
        f"source_version = {_toml_str(gtm.version)}",
        f"source_sha256 = {_toml_str(gtm.sha256)}",
        f"source_sha256_matches_known = {str(gtm.sha256 == KNOWN_SHA256).lower()}",
        f"imported_from = {_toml_str(Path(mat_path).resolve())}",
        f"mass_properties_source = {_toml_str('gtm_design/config/AC_baseparams_T2.m @ ' + SOURCE_COMMIT + ' (values transcribed in spin_ocp.importers.gtm.REFERENCE)')}",
        'generator = "spin-ocp import gtm (spin_ocp.importers.gtm.import_gtm)"',
        'changes = "CHANGELOG.md"',
        "",
    ])


def import_gtm(mat_path, out_dir, force=False, grid=None) -> Path:
    """Convert NASA's GTM T2 .mat into a spin_ocp aircraft folder ``out_dir``; returns it.

    ``out_dir`` must lie outside the spin_ocp repository (NOSA 1.3: the project does not
    distribute NASA's data). Refuses to overwrite existing outputs unless ``force``.
    ``grid`` overrides entries of :data:`DEFAULT_GRID` (degrees; also 'alpha', 'omega_star').
    """
    from ..aerodata.database import write_database
    from ..results import output_dir

    out = Path(out_dir).expanduser()
    root = _repository_root()
    if root is not None and out.resolve().is_relative_to(root.resolve()):
        raise SpinOcpError(f"{out}: inside the spin_ocp repository ({root}); NASA's data (NOSA 1.3) "
                           "must not be written there. Choose an output folder outside it, e.g. ~/spin_ocp_aircraft/gtm_t2")
    gtm = read_gtm_mat(mat_path)
    out = output_dir(out, OUTPUT_NAMES, force)
    g = {**DEFAULT_GRID, **(grid or {})}
    db = build_database(gtm, g)
    alpha_deg = db.base_breakpoints[3] / DEG
    processed = out / "processed"
    if force and processed.is_dir():
        for old in list(processed.glob("base_*.csv")) + list(processed.glob("aileron_*.csv")):
            old.unlink()  # stale blocks of an earlier grid would otherwise join the data base
    comment = (f"NASA GTM T2 aero data, converted by spin_ocp.importers.gtm from {SOURCE_PATH} "
               f"(sha256 {gtm.sha256}).\n{LICENCE}. {NASA_NOTICE}\n"
               "Modified: see CHANGELOG.md. Moments about the c.g. (21.99 % MAC), body axes.")
    write_database(processed, db, comment, overwrite=force)
    (out / "aircraft.toml").write_text(_aircraft_toml(g))
    (out / "NOSA_NOTICE.md").write_text(_notice_md(gtm.sha256))
    (out / "CHANGELOG.md").write_text(_changelog_md(gtm, g, alpha_deg))
    (out / "metadata.toml").write_text(_metadata_toml(gtm, mat_path))
    return out


__all__ = ["import_gtm", "read_gtm_mat", "build_database", "base_coefficients", "rudder_increment",
           "aileron_increment", "damping_derivatives", "transfer_to_cg", "reference_geometry",
           "GtmChecksumWarning", "KNOWN_SHA256", "REFERENCE", "SPIN_TARGET", "DEFAULT_GRID"]


# ---- NASA's piloted spin target as a trim objective ------------------------------------------------
#: scales of the distance to NASA's target in :func:`target_spin_trim` (one unit of the norm each)
TARGET_SCALES = {"alpha": 1 * DEG, "beta": 1 * DEG, "V": 1.0, "rate": 0.1}


def spin_target_state(target=None):
    """NASA's target in spin_ocp terms: V (TAS, ISA at the target altitude), alpha, beta, body
    rates, Omega = -|omega| (left spin) and the (theta, phi) at which omega would be vertical."""
    from ..atmosphere import RHO0_KGPM3, density

    t = dict(SPIN_TARGET if target is None else target)
    h = t["altitude_ft"] * FT
    V = t["speed_kt_eas"] * KT * np.sqrt(RHO0_KGPM3 / float(density(h)))
    w = np.array([t["p_rps"], t["q_rps"], t["r_rps"]])
    Om = np.sign(w[2]) * np.linalg.norm(w)  # Omega takes the sign of the yaw rate (left spin: < 0)
    k = w / Om  # k_B = (-sin theta, sin phi cos theta, cos phi cos theta)
    th = -np.arcsin(k[0])
    ph = np.arctan2(k[1], k[2])
    return {"altitude_m": h, "V": V, "alpha": t["alpha_deg"] * DEG, "beta": t["beta_deg"] * DEG,
            "p": w[0], "q": w[1], "r": w[2], "Omega": Om, "theta": th, "phi": ph}


def target_spin_trim(model, target=None, match="rates", scales=None, guesses=None, thrust_N=0.0,
                     limits=None):
    """Steady spin (6 equations of ``spin_residual_function``, residual = 0) with the controls
    (de, dr, da) free within their limits, nearest to NASA's piloted spin target.

    Objective: sum of squared scaled deviations of alpha, beta, V and, with ``match="rates"``,
    the body rates p, q, r (our steady spin has omega = Omega k_B vertical, so matching p, q, r
    also fixes theta, phi); with ``match="omega"``, Omega = |omega| instead of the rates.
    Scales :data:`TARGET_SCALES` (1 deg, 1 deg, 1 m/s, 0.1 rad/s). Ipopt (casadi.nlpsol), one
    solve per guess (z, u[3]); the best converged one is returned as a dict (SI/rad).
    """
    import casadi as ca

    from ..spin.trim import spin_mode_from_z, spin_residual_function

    tg = spin_target_state(target)
    sc = dict(TARGET_SCALES, **(scales or {}))
    F = spin_residual_function(model)
    z, u3 = ca.MX.sym("z", 6), ca.MX.sym("u", 3)
    V, al, be, Om, th, ph = (z[i] for i in range(6))
    kb = ca.vertcat(-ca.sin(th), ca.sin(ph) * ca.cos(th), ca.cos(ph) * ca.cos(th))
    dev = [(al - tg["alpha"]) / sc["alpha"], (be - tg["beta"]) / sc["beta"], (V - tg["V"]) / sc["V"]]
    if match == "rates":
        w = Om * kb
        dev += [(w[i] - tg[n]) / sc["rate"] for i, n in enumerate("pqr")]
    elif match == "omega":
        dev += [(Om - tg["Omega"]) / sc["rate"]]
    else:
        raise SpinOcpError(f"match must be 'rates' or 'omega', got {match!r}")
    dev = ca.vertcat(*dev)
    g = F(z, ca.vertcat(u3, thrust_N), tg["altitude_m"])
    lim = dict(model.aircraft.controls.limits, **(limits or {}))
    lbx = np.r_[5.0, -5 * DEG, -45 * DEG, -15.0, -89.5 * DEG, -89.5 * DEG, [lim[n][0] for n in ("de", "dr", "da")]]
    ubx = np.r_[250.0, 95 * DEG, 45 * DEG, -1e-3, 89.5 * DEG, 89.5 * DEG, [lim[n][1] for n in ("de", "dr", "da")]]
    x = ca.vertcat(z, u3)
    solver = ca.nlpsol("gtm_target_spin_trim", "ipopt", {"x": x, "f": ca.sumsqr(dev), "g": g},
                       {"print_time": False, "error_on_fail": False,
                        "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-10, "constr_viol_tol": 1e-11,
                                  "max_iter": 500}})
    z_t = [tg["V"], tg["alpha"], tg["beta"], tg["Omega"], tg["theta"], tg["phi"]]
    if guesses is None:
        guesses = [z_t + [-30 * DEG, 30 * DEG, 30 * DEG], z_t + [-20 * DEG, 20 * DEG, 10 * DEG],
                   z_t + [-30 * DEG, 45 * DEG, 0.0]]
    best = None
    for x0 in guesses:
        x0 = np.clip(np.asarray(x0, float), lbx + 1e-9, ubx - 1e-9)
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
        xs = np.asarray(sol["x"], float).ravel()
        res = float(np.linalg.norm(np.asarray(F(xs[:6], np.r_[xs[6:], thrust_N], tg["altitude_m"]), float)))
        status = solver.stats()["return_status"]
        if res <= 1e-9 and (best is None or float(sol["f"]) < best["objective"]):
            best = {"objective": float(sol["f"]), "z": xs[:6], "u": np.r_[xs[6:], thrust_N],
                    "residual_norm": res, "status": status, "guess": x0}
    if best is None:
        raise SpinOcpError("target_spin_trim: no steady spin converged from any guess")
    mode = spin_mode_from_z(model, best["z"], best["u"], tg["altitude_m"], best["residual_norm"])
    best["mode"] = mode
    best["target"] = tg
    best["match"] = match
    wn = np.array([mode.p, mode.q, mode.r])
    wt = np.array([tg["p"], tg["q"], tg["r"]])
    best["deviation"] = {"alpha_deg": (mode.alpha - tg["alpha"]) / DEG, "beta_deg": (mode.beta - tg["beta"]) / DEG,
                         "V_mps": mode.V - tg["V"], "Omega_radps": mode.Omega - tg["Omega"],
                         "p_radps": wn[0] - wt[0], "q_radps": wn[1] - wt[1], "r_radps": wn[2] - wt[2],
                         "rate_direction_deg": float(np.degrees(np.arccos(np.clip(
                             wn @ wt / np.linalg.norm(wn) / np.linalg.norm(wt), -1, 1))))}
    return best
