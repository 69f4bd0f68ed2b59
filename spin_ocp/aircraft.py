"""Aircraft definitions: geometry, mass properties, control limits, thrust, and the aero data base.

An aircraft is a folder ``tables/<name>/`` with ``aircraft.toml`` (degrees and other edge units
carry their unit in the key) and a processed data base folder. ``load_aircraft`` validates the
file and returns a frozen :class:`Aircraft`; CasADi interpolants are built on first use and
cached on that instance (never at import time, never shared between instances).
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass
from functools import cached_property
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import AircraftError, ControlLimitError, InputError
from .units import DEG


def shipped_tables_dir() -> Path:
    """Folder of the shipped aircraft: $SPIN_OCP_TABLES if set, else the package data
    ``spin_ocp/tables`` of an installed wheel (found through ``importlib.resources``), else the
    repository's top-level ``tables/`` (a clone or an editable install, where that folder is the
    source the wheel's copy is built from)."""
    if os.environ.get("SPIN_OCP_TABLES"):
        return Path(os.environ["SPIN_OCP_TABLES"])
    return shipped_dir("tables")


def shipped_dir(name) -> Path:
    """A folder shipped with spin_ocp (``tables`` or ``problems``): the package data of an
    installed wheel, else the repository's top-level folder of that name."""
    packaged = Path(str(resources.files("spin_ocp") / name))
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parent.parent / name


def find_problem_file(path, option="problem file") -> Path:
    """``path`` if it is a file; else, for a relative ``problems/...`` path, the shipped copy
    (so the documented defaults work from any folder and from a wheel). Raises
    :class:`~spin_ocp.errors.InputError` naming ``option`` when neither exists."""
    p = Path(path)
    if p.is_file():
        return p
    parts = p.parts
    if not p.is_absolute() and parts and parts[0] == "problems":
        shipped = shipped_dir("problems").joinpath(*parts[1:])
        if shipped.is_file():
            return shipped
    raise InputError(f"{option} = {path}: no such file (give the path of an existing TOML file)")


#: where the shipped aircraft live (see :func:`shipped_tables_dir`), resolved once at import
TABLES_DIR = shipped_tables_dir()
CONTROLS = ("de", "dr", "da")


@dataclass(frozen=True)
class Geometry:
    """Reference geometry: wing area S (m^2), span b (m), mean aerodynamic chord cbar (m)."""

    S_m2: float
    b_m: float
    cbar_m: float


@dataclass(frozen=True)
class MassProperties:
    """Mass (kg) and inertia about the c.g. in body axes (kg m^2); Ixz as in I = [[Ixx,0,-Ixz],...]."""

    mass_kg: float
    Ixx: float
    Iyy: float
    Izz: float
    Ixz: float = 0.0
    xcg_cbar: float = float("nan")

    @property
    def inertia(self) -> np.ndarray:
        """Inertia tensor, kg m^2 (Ixz enters with the usual minus sign)."""
        return np.array([[self.Ixx, 0.0, -self.Ixz], [0.0, self.Iyy, 0.0], [-self.Ixz, 0.0, self.Izz]])


@dataclass(frozen=True)
class ControlLimits:
    """Deflection limits (rad) and rate limits (rad/s) per control, keys 'de', 'dr', 'da'."""

    limits: dict
    rate_limits: dict

    def check(self, name, value, where=""):
        """Raise :class:`ControlLimitError` if ``value`` (rad) is outside the limits of ``name``."""
        lo, hi = self.limits[name]
        if not (lo - 1e-9 <= value <= hi + 1e-9):
            raise ControlLimitError(
                f"{where}{name} = {value / DEG:.3g} deg is outside its limits "
                f"[{lo / DEG:.3g}, {hi / DEG:.3g}] deg; choose a deflection inside them")


@dataclass(frozen=True)
class Thrust:
    """Thrust along the body x-axis through the c.g., a control input in newtons in [0, max_N]."""

    max_N: float


@dataclass(frozen=True)
class Envelope:
    """Structural and speed limits: load factor (g) and never-exceed true airspeed (m/s)."""

    n_max: float
    n_min: float
    Vne_mps: float


@dataclass(frozen=True)
class Aircraft:
    """An aircraft: everything the model needs, immutable. Build models from it, never mutate it."""

    name: str
    folder: Path
    title: str
    synthetic: bool
    provenance: str
    geometry: Geometry
    mass: MassProperties
    controls: ControlLimits
    thrust: Thrust
    envelope: Envelope
    database_dir: Path
    damping: str = "diagonal"
    #: declared in aircraft.toml [report_comparison]: this aircraft stands for the report's, so
    #: spin-modes shows Hill & Martin's Table 1 beside its modes at the Table-1 controls
    table1: bool = False
    table1_caveat: str = ""  #: what the Table-1 agreement means for this aircraft's data

    @cached_property
    def data_statement(self) -> str:
        """Where the aerodynamic data come from: ``statement`` of the folder's metadata.toml
        (e.g. SYNTHETIC strip-theory tables, converted NASA data), else ``provenance``."""
        try:
            meta = tomllib.loads((self.folder / "metadata.toml").read_text())
        except (OSError, tomllib.TOMLDecodeError):
            meta = {}
        statement = meta.get("statement")
        return " ".join(statement.split()) if isinstance(statement, str) and statement.strip() else self.provenance

    @cached_property
    def database(self):
        """The processed data base (validated arrays), read on first use."""
        from .aerodata.database import load_database

        return load_database(self.database_dir)

    @cached_property
    def aero(self):
        """The aerodynamic model (CasADi interpolants), built on first use for this instance."""
        from .aero import TableAero, check_control_ranges

        if self.damping == "full" and not self.database.damping_full:
            raise AircraftError(f"{self.folder / 'aircraft.toml'} [aero]: damping = 'full' but "
                                f"{self.database_dir / 'damping.csv'} has only the diagonal terms (Clp, Cmq, Cnr); "
                                "add the six off-diagonal columns or set damping = 'diagonal'")
        aero = TableAero(self.database, full_damping=(self.damping == "full"))
        check_control_ranges(aero, self.controls.limits, self.folder / "aircraft.toml")
        return aero

    @property
    def label(self) -> str:
        """Short provenance label for figures and results."""
        return f"{self.title}" + (" (SYNTHETIC data, not the real aircraft's)" if self.synthetic else "")


def _need(d, key, where):
    if key not in d:
        raise AircraftError(f"{where}: missing key '{key}'")
    return d[key]


def _number(d, key, where):
    val = _need(d, key, where)
    if isinstance(val, bool) or not isinstance(val, (int, float)):
        raise AircraftError(f"{where}: key '{key}' must be a number, got {val!r}")
    return float(val)


def _positive(d, key, where):
    val = _number(d, key, where)
    if not val > 0:
        raise AircraftError(f"{where}: '{key}' must be positive, got {val}")
    return val


def _check_keys(d, allowed, where):
    unknown = sorted(set(d) - set(allowed))
    if unknown:
        raise AircraftError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")


def resolve_folder(name_or_path) -> Path:
    """A folder holding aircraft.toml: a path, or the name of a shipped aircraft."""
    p = Path(name_or_path)
    if (p / "aircraft.toml").exists():
        return p
    if p.name == "aircraft.toml" and p.exists():
        return p.parent
    cand = TABLES_DIR / str(name_or_path)
    if (cand / "aircraft.toml").exists():
        return cand
    if not TABLES_DIR.is_dir():
        raise AircraftError(f"unknown aircraft '{name_or_path}': the shipped aircraft folder {TABLES_DIR} does not "
                            "exist (reinstall spin_ocp: its wheel carries them as "
                            "spin_ocp/tables; or set SPIN_OCP_TABLES to a tables/ folder, or pass the path of a folder "
                            "with aircraft.toml)")
    known = sorted(d.name for d in TABLES_DIR.iterdir() if (d / "aircraft.toml").exists())
    raise AircraftError(f"unknown aircraft '{name_or_path}': no aircraft.toml there or in {TABLES_DIR}; "
                        f"shipped aircraft: {known}; or pass the path of a folder with aircraft.toml")


def load_aircraft(name_or_path) -> Aircraft:
    """Load and validate ``aircraft.toml`` of a shipped aircraft (by name) or a folder (by path)."""
    folder = resolve_folder(name_or_path)
    where = str(folder / "aircraft.toml")
    try:
        cfg = tomllib.loads((folder / "aircraft.toml").read_text())
    except tomllib.TOMLDecodeError as exc:
        raise AircraftError(f"{where}: not valid TOML ({exc})") from None
    sections = ("name", "title", "synthetic", "provenance", "geometry", "mass", "controls", "thrust",
                "envelope", "aero", "report_comparison")
    _check_keys(cfg, sections, where)
    for s in ("geometry", "mass", "controls", "thrust", "envelope", "aero"):
        if not isinstance(cfg.get(s), dict):
            raise AircraftError(f"{where}: missing section [{s}]")
    g, m, c, t, e, a = (cfg[s] for s in ("geometry", "mass", "controls", "thrust", "envelope", "aero"))
    _check_keys(g, ("S_m2", "b_m", "cbar_m"), where + " [geometry]")
    geometry = Geometry(*(_positive(g, k, where + " [geometry]") for k in ("S_m2", "b_m", "cbar_m")))
    _check_keys(m, ("mass_kg", "Ixx_kgm2", "Iyy_kgm2", "Izz_kgm2", "Ixz_kgm2", "xcg_cbar"), where + " [mass]")
    mass = MassProperties(*(_positive(m, k, where + " [mass]") for k in ("mass_kg", "Ixx_kgm2", "Iyy_kgm2",
                                                                         "Izz_kgm2")),
                          Ixz=_number(m, "Ixz_kgm2", where + " [mass]") if "Ixz_kgm2" in m else 0.0, xcg_cbar=float(m.get("xcg_cbar", float("nan"))))
    ev = np.linalg.eigvalsh(mass.inertia)
    if ev.min() <= 0 or 2 * ev.max() > ev.sum() + 1e-9:
        raise AircraftError(f"{where} [mass]: inertia tensor is not physical (principal moments {ev}); "
                            "each principal moment must be positive and at most the sum of the other two")
    limits, rates = {}, {}
    _check_keys(c, [f"{n}_deg" for n in CONTROLS] + [f"{n}_rate_dps" for n in CONTROLS], where + " [controls]")
    for n in CONTROLS:
        lim = _need(c, f"{n}_deg", where + " [controls]")
        if not (isinstance(lim, list) and len(lim) == 2 and lim[0] < 0 < lim[1]):
            raise AircraftError(f"{where} [controls]: '{n}_deg' must be [min, max] with min < 0 < max, got {lim!r}")
        limits[n] = (lim[0] * DEG, lim[1] * DEG)
        rates[n] = _positive(c, f"{n}_rate_dps", where + " [controls]") * DEG
    _check_keys(t, ("max_N",), where + " [thrust]")
    thrust = Thrust(_number(t, "max_N", where + " [thrust]"))
    if thrust.max_N < 0:
        raise AircraftError(f"{where} [thrust]: 'max_N' must be >= 0, got {thrust.max_N}")
    _check_keys(e, ("n_max", "n_min", "Vne_mps"), where + " [envelope]")
    we = where + " [envelope]"
    envelope = Envelope(_positive(e, "n_max", we), _number(e, "n_min", we), _positive(e, "Vne_mps", we))
    _check_keys(a, ("database", "damping"), where + " [aero]")
    damping = a.get("damping", "diagonal")
    if damping not in ("diagonal", "full"):
        raise AircraftError(f"{where} [aero]: damping must be 'diagonal' or 'full', got {damping!r}")
    rc = cfg.get("report_comparison", {})
    if not isinstance(rc, dict):
        raise AircraftError(f"{where}: [report_comparison] must be a table")
    _check_keys(rc, ("table1", "caveat"), where + " [report_comparison]")
    if not isinstance(rc.get("table1", False), bool) or not isinstance(rc.get("caveat", ""), str):
        raise AircraftError(f"{where} [report_comparison]: 'table1' must be true or false and 'caveat' a string")
    return Aircraft(table1=rc.get("table1", False), table1_caveat=rc.get("caveat", ""),
                    name=str(cfg.get("name", folder.name)), folder=folder, title=str(cfg.get("title", folder.name)),
                    synthetic=bool(cfg.get("synthetic", False)), provenance=str(cfg.get("provenance", "")),
                    geometry=geometry, mass=mass, controls=ControlLimits(limits, rates), thrust=thrust,
                    envelope=envelope, database_dir=folder / str(_need(a, "database", where + " [aero]")),
                    damping=damping)
