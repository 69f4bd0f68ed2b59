"""Strip-theory rotary-balance model of a Wamira-like basic trainer (SYNTHETIC).

This is a physically motivated model of the project's own, tuned to reproduce the
spin of Hill & Martin (1990) Table 1. It is NOT the Wamira's wind-tunnel data.

Components (body axes x forward, y starboard, z down, origin at the c.g.):

* wing: ``n_wing_strips`` strips per semispan, trapezoidal planform, unswept quarter-chord
  line, low wing, dihedral, incidence, linear washout, ailerons on an outboard span band;
* tailplane: strips per semispan, downwash from the wing, elevator;
* fin + rudder: strips up the fin, swept quarter-chord line, lower part shielded by the
  tailplane wake at high angle of attack;
* fuselage: cross-flow strips from nose to tail with separate lateral and vertical
  cross-flow drag coefficients, plus an axial parasite drag;
* constant asymmetry increments (``asym_Cy``, ``asym_Cl``, ``asym_Cn``) standing for the
  propeller/rigging asymmetry of a real aircraft (zero => exactly spin-symmetric).

Each strip sees the local velocity ``V_body + omega x r``; only the velocity component
in the section plane counts (independence principle).  The local angle of attack covers
+-180 deg; the section normal and chordwise force curves blend an attached branch (lift
slope, control effectiveness, partial leading-edge suction) smoothly (logistic in
sin^2 alpha) into a separated branch (flat "plateau" normal force, residual forward
chordwise force collapsing near ``ct_sep_alpha_rad``).  All functions are smooth and
2*pi periodic in the local angle, odd (normal force) or even (chordwise force), which is
what makes the y -> -y mirror symmetry exact.

All inputs are SI/radians; rates enter non-dimensionally (p b/2V, q cbar/2V, r b/2V) so
the airspeed drops out. Pure numpy; nothing is built at import time.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, fields

import numpy as np

__all__ = [
    "StripParameters",
    "body_coefficients",
    "rotary_coefficients",
    "damping_matrix",
    "strip_geometry",
    "section_coefficients",
    "dip_window",
]

_DEG = np.pi / 180.0
#: c.g. position (fraction of the MAC aft of its leading edge) at which the tail, fin and fuselage
#: x positions of :class:`StripParameters` are given; a different ``cg_frac_cbar`` moves all of them
#: (and the wing) relative to the c.g., i.e. it moves the c.g. in an otherwise unchanged airframe
CG_REF_FRAC = 0.32


@dataclass(frozen=True)
class StripParameters:
    """Every geometric and aerodynamic parameter of the strip model (SI units, radians), and the
    synthetic aircraft's moments of inertia.

    Lengths in m, areas in m^2, angles in rad, slopes per rad, coefficients
    dimensionless. Positions are body axes relative to the c.g. (x fwd, y stbd, z down).
    The defaults ARE the calibrated Wamira-like set; ``TUNED`` marks the values that were
    tuned to the report's Table 1 spin and 90 kt glide (tables/wamira_like/MODEL.md).
    """

    # --- reference geometry -------------------------------------------------------
    S_m2: float = 20.0                 # wing reference area
    b_m: float = 11.0                  # wing span
    taper: float = 0.5                 # tip chord / root chord (trapezoid to the centreline)
    cg_frac_cbar: float = 0.32         # c.g. aft of the MAC leading edge, fraction of the MAC
    cbar_ref_m: float = 1.89           # reference chord for Cm and q_hat (geometric MAC 1.8855 m)

    # --- wing -------------------------------------------------------------------------
    n_wing_strips: int = 20            # strips per semispan
    wing_z_m: float = 0.40             # wing root quarter-chord below the c.g. (low wing) TUNED
    dihedral_rad: float = 9.5 * _DEG   # TUNED (8 deg start): spin beta by roll
    incidence_rad: float = 5.0 * _DEG  # root incidence to the body x axis
    washout_rad: float = 2.0 * _DEG    # tip incidence lower by this (linear in span)
    wing_rig_asym_rad: float = 0.0     # rigging asymmetry: right wing incidence +x/2, left -x/2
    aileron_eta_in: float = 0.50       # aileron inboard end, fraction of semispan
    aileron_eta_out: float = 0.95      # aileron outboard end
    aileron_tau: float = 0.45          # attached-flow effectiveness d(alpha)/d(delta)
    aileron_kappa: float = 0.20        # separated-flow effectiveness

    # --- wing section curves --------------------------------------------------------
    wing_lift_slope: float = 5.17      # attached slope (3-D corrected), 1/rad; TUNED: glide alpha
    wing_alpha_stall_rad: float = 17.0 * _DEG  # TUNED (16 deg start)
    wing_stall_width_rad: float = 2.0 * _DEG   # width of the attached->separated blend
    cn_sep_amp: float = 1.24           # separated normal force: A sin a (sin^2 a + eps^2)^-(p/2)
    cn_sep_power: float = 0.882        # p: 0 pure sine, ->1 flat plateau; TUNED: spin beta
    cn_sep_eps: float = 0.10           # rounding of the plateau curve near sin a = 0
    suction_eff: float = 0.50          # attached LE suction fraction (lumps induced drag) TUNED
    cd0_section: float = 0.012         # section friction drag (chordwise)
    ct_sep_amp: float = 0.350          # residual forward chord force, separated; TUNED: spin alpha
    ct_sep_alpha_rad: float = 52.5 * _DEG      # local angle where it collapses; TUNED (49 deg, v1)
    ct_sep_width_rad: float = 6.0 * _DEG       # width of the collapse (3 deg v1: too sharp for the 10 deg table grid)
    # post-stall normal-force dip of the WING sections (separated branch multiplied by
    # 1 + cn_dip_amp * bump, bump a smooth window between two local angles): amp < 0 makes the
    # section C_N fall past the stall (negative slope), so the down-going wing autorotates
    cn_dip_amp: float = 0.0            # relative change at the bottom of the dip (-1..0)
    cn_dip_start_rad: float = 17.0 * _DEG      # local angle of the window's rising edge
    cn_dip_end_rad: float = 26.0 * _DEG        # local angle of the window's falling edge
    cn_dip_width_rad: float = 2.0 * _DEG       # width of both edges

    # --- tailplane --------------------------------------------------------------------
    n_tail_strips: int = 6             # per semispan
    tail_S_m2: float = 3.27            # TUNED (4.0 start): spin Om* by pitch
    tail_span_m: float = 3.8
    tail_taper: float = 0.6
    tail_x_m: float = -5.3             # tail quarter-chord x (arm)
    tail_z_m: float = -0.15
    tail_incidence_rad: float = 0.3 * _DEG  # TUNED: glide elevator -2.6 deg
    tail_lift_slope: float = 3.6       # 1/rad, low aspect ratio
    tail_alpha_stall_rad: float = 18.0 * _DEG
    tail_eta: float = 0.90             # dynamic-pressure ratio at the tail
    downwash_gain: float = 0.40        # d(eps)/d(alpha) in attached flow
    elevator_tau: float = 0.55         # 40 % chord elevator
    elevator_kappa: float = 0.25
    # tailplane in the stalled wing's wake: dynamic-pressure loss tail_wake_depth * (1 - w_att),
    # w_att the wing's attached-flow weight, until the wake passes above the tailplane at body
    # alpha tail_wake_alpha_end (logistic in sin alpha, width tail_wake_width); 0 = no wake
    tail_wake_depth: float = 0.0
    tail_wake_alpha_end_rad: float = 35.0 * _DEG
    tail_wake_width_rad: float = 5.0 * _DEG

    # --- fin and rudder ---------------------------------------------------------------
    n_fin_strips: int = 10
    fin_S_m2: float = 2.1
    fin_height_m: float = 1.6
    fin_taper: float = 0.6
    fin_x_m: float = -5.55             # root quarter-chord x
    fin_z_root_m: float = -0.35        # fin root (top of rear fuselage)
    fin_sweep_rad: float = 30.0 * _DEG # quarter-chord sweep
    fin_lift_slope: float = 3.0        # 1/rad, low aspect ratio
    fin_alpha_stall_rad: float = 20.0 * _DEG
    rudder_tau: float = 0.58           # 45 % chord rudder
    rudder_kappa: float = 0.30
    fin_shield_height_m: float = 0.55  # fin height immersed in the tailplane wake
    fin_shield_depth: float = 0.6      # dynamic-pressure loss in the wake (0..1)
    fin_shield_alpha_rad: float = 35.0 * _DEG  # body alpha at which the wake reaches the fin
    fin_shield_width_rad: float = 8.0 * _DEG

    # --- fuselage ---------------------------------------------------------------------
    n_fuse_strips: int = 24
    fuse_x_nose_m: float = 3.3
    fuse_x_tail_m: float = -7.0
    fuse_max_width_m: float = 1.10
    fuse_max_height_m: float = 1.45
    fuse_cd_lateral: float = 0.40      # cross-flow drag, flow along y (sees the height); TUNED (0.60 v1): yaw damping
    fuse_cd_vertical: float = 0.80     # cross-flow drag, flow along z (sees the width) TUNED
    fuse_cd0: float = 0.022            # axial parasite drag of fuselage, canopy, gear, etc. (on S)

    # --- asymmetry (propeller / rigging), added as constants --------------------------
    asym_Cy: float = 0.0
    asym_Cl: float = -0.0055           # TUNED: glide aileron -1.9 deg
    asym_Cn: float = -0.0019           # TUNED: glide rudder +1.8 deg

    # --- moments of inertia about the c.g., body axes (kg m^2) ------------------------
    # not used by the strip model (the tables do not depend on them): they belong to the same
    # synthetic aircraft, so a calibration can search them, and an installed set writes them
    # with the c.g. to aircraft.toml (MODEL.md section 5 argues the estimates)
    Ixx_kgm2: float = 3000.0
    Iyy_kgm2: float = 6500.0
    Izz_kgm2: float = 9500.0

    @property
    def root_chord_m(self) -> float:
        return 2.0 * self.S_m2 / (self.b_m * (1.0 + self.taper))

    @property
    def mac_m(self) -> float:
        """Geometric mean aerodynamic chord of the trapezoidal wing."""
        lam = self.taper
        return 2.0 / 3.0 * self.root_chord_m * (1 + lam + lam**2) / (1 + lam)

    @property
    def cbar_m(self) -> float:
        """Reference chord used to normalise Cm and q_hat (= aircraft.toml cbar_m)."""
        return self.cbar_ref_m

    def replace(self, **changes) -> "StripParameters":
        import dataclasses

        return dataclasses.replace(self, **changes)

    def symmetric(self) -> "StripParameters":
        """The same aircraft with the asymmetries (increments and wing rigging) set to zero."""
        return self.replace(asym_Cy=0.0, asym_Cl=0.0, asym_Cn=0.0, wing_rig_asym_rad=0.0)

    def inertia_problem(self) -> str | None:
        """Why the moments of inertia cannot be a rigid body's (positive, each at most the sum of
        the other two), or None if they can."""
        ix, iy, iz = self.Ixx_kgm2, self.Iyy_kgm2, self.Izz_kgm2
        if min(ix, iy, iz) <= 0.0:
            return f"moments of inertia must be positive, got Ixx {ix:g}, Iyy {iy:g}, Izz {iz:g} kg m^2"
        for name, a, rest in (("Ixx", ix, iy + iz), ("Iyy", iy, ix + iz), ("Izz", iz, ix + iy)):
            if a > rest * (1.0 + 1e-12):
                return (f"{name} {a:g} kg m^2 exceeds the sum of the other two ({rest:g}): no rigid body "
                        "has these moments of inertia; lower it or raise the others")
        return None

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


# ------------------------------------------------------------------------------------
# geometry
# ------------------------------------------------------------------------------------
# strip "kinds" for the section curves
_WING, _TAIL, _FIN = 0, 1, 2


@functools.lru_cache(maxsize=64)
def strip_geometry(params: StripParameters) -> dict:
    """Arrays describing all lifting strips (cached per parameter set).

    Returns a dict of arrays with leading dimension N (strips): ``r`` (N,3) quarter-chord
    point, ``et`` chord unit vector (forward), ``en`` normal unit vector (lift side),
    ``es`` spanwise unit vector, ``chord``, ``width`` (strip span), ``incidence``,
    ``kind``, control masks/signs ``ke``, ``kr``, ``ka`` (local flap deflection =
    ke*de + kr*dr + ka*da), ``eta`` (dynamic-pressure ratio), ``shield`` (fraction of
    the strip in the tailplane wake), ``downwash`` (1 for tail strips).
    """
    p = params
    rows = []

    def add(r, et, en, chord, width, inc, kind, ke=0.0, kr=0.0, ka=0.0, eta=1.0,
            shield=0.0, dw=0.0):
        rows.append((r, et, en, chord, width, inc, kind, ke, kr, ka, eta, shield, dw))

    # wing ------------------------------------------------------------------------------
    n = p.n_wing_strips
    semi = p.b_m / 2.0
    cr = p.root_chord_m
    x_qc = (p.cg_frac_cbar - 0.25) * p.mac_m  # unswept quarter-chord line ahead of c.g.
    dx_cg = (p.cg_frac_cbar - CG_REF_FRAC) * p.mac_m  # c.g. aft of its reference: airframe moves fwd
    edges = np.linspace(0.0, semi, n + 1)
    mids = 0.5 * (edges[1:] + edges[:-1])
    dy = np.diff(edges)
    G = p.dihedral_rad
    for side in (+1.0, -1.0):
        for y, w in zip(mids, dy):
            eta_s = y / semi
            chord = cr * (1.0 - (1.0 - p.taper) * eta_s)
            r = np.array([x_qc, side * y * 1.0, p.wing_z_m - y * np.tan(G)])
            et = np.array([1.0, 0.0, 0.0])
            en = np.array([0.0, -side * np.sin(G), -np.cos(G)])
            inc = p.incidence_rad - p.washout_rad * eta_s + 0.5 * side * p.wing_rig_asym_rad
            on_ail = float(p.aileron_eta_in <= eta_s <= p.aileron_eta_out)
            # strip span measured along the dihedral line
            add(r, et, en, chord, w / np.cos(G), inc, _WING, ka=side * on_ail)

    # tailplane -------------------------------------------------------------------------
    n = p.n_tail_strips
    semi_t = p.tail_span_m / 2.0
    crt = 2.0 * p.tail_S_m2 / (p.tail_span_m * (1.0 + p.tail_taper))
    edges = np.linspace(0.0, semi_t, n + 1)
    mids = 0.5 * (edges[1:] + edges[:-1])
    dy = np.diff(edges)
    for side in (+1.0, -1.0):
        for y, w in zip(mids, dy):
            chord = crt * (1.0 - (1.0 - p.tail_taper) * y / semi_t)
            r = np.array([p.tail_x_m + dx_cg, side * y * 1.0, p.tail_z_m])
            add(r, np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0]), chord, w,
                p.tail_incidence_rad, _TAIL, ke=1.0, eta=p.tail_eta, dw=1.0)

    # fin -----------------------------------------------------------------------------
    n = p.n_fin_strips
    crf = 2.0 * p.fin_S_m2 / (p.fin_height_m * (1.0 + p.fin_taper))
    edges = np.linspace(0.0, p.fin_height_m, n + 1)
    mids = 0.5 * (edges[1:] + edges[:-1])
    dz = np.diff(edges)
    for h, w in zip(mids, dz):
        chord = crf * (1.0 - (1.0 - p.fin_taper) * h / p.fin_height_m)
        r = np.array([p.fin_x_m + dx_cg - h * np.tan(p.fin_sweep_rad), 0.0, p.fin_z_root_m - h])
        # normal to port: positive local angle = flow from starboard (beta > 0)
        # rudder positive trailing edge to port => force to starboard => local angle - tau*dr
        shield = 1.0 / (1.0 + np.exp(-(p.fin_shield_height_m - h) / 0.08))
        add(r, np.array([1.0, 0.0, 0.0]), np.array([0.0, -1.0, 0.0]), chord, w, 0.0, _FIN,
            kr=-1.0, shield=shield)

    cols = list(zip(*rows))
    names = ("r", "et", "en", "chord", "width", "incidence", "kind", "ke", "kr", "ka", "eta", "shield",
             "downwash")  # the order of add()'s row tuple
    g = {n: np.array(c) for n, c in zip(names, cols)}
    g["kind"] = g["kind"].astype(int)
    # rotate the section axes by the incidence (leading edge up) about the spanwise axis, so
    # the section forces act along the true chord and normal of the rigged surface
    ci = np.cos(g["incidence"])[:, None]
    si = np.sin(g["incidence"])[:, None]
    et0, en0 = g["et"], g["en"]
    g["et"] = ci * et0 + si * en0
    g["en"] = ci * en0 - si * et0
    g["es"] = np.cross(g["en"], g["et"])  # spanwise unit vector (sign irrelevant)
    kind = g["kind"]

    def per_kind(wing, tail, fin):
        return np.where(kind == _WING, wing, np.where(kind == _TAIL, tail, fin)).astype(float)

    g["lift_slope"] = per_kind(p.wing_lift_slope, p.tail_lift_slope, p.fin_lift_slope)
    g["alpha_stall"] = per_kind(p.wing_alpha_stall_rad, p.tail_alpha_stall_rad,
                                p.fin_alpha_stall_rad)
    g["tau"] = per_kind(p.aileron_tau, p.elevator_tau, p.rudder_tau)
    g["kappa"] = per_kind(p.aileron_kappa, p.elevator_kappa, p.rudder_kappa)
    g["dip"] = per_kind(1.0, 0.0, 0.0)  # the post-stall C_N dip acts on the wing sections only
    # ailerons only act on aileron strips; flap effectiveness zero elsewhere is handled by ka=0

    # fuselage -----------------------------------------------------------------------------
    nf = p.n_fuse_strips
    xe = np.linspace(p.fuse_x_nose_m, p.fuse_x_tail_m, nf + 1) + dx_cg
    xm = 0.5 * (xe[1:] + xe[:-1])
    dx = np.abs(np.diff(xe))
    L = p.fuse_x_nose_m - p.fuse_x_tail_m
    s = (p.fuse_x_nose_m + dx_cg - xm) / L  # 0 at nose, 1 at tail
    # smooth body of revolution-like shape: full section from 15 % to 40 %, tapering to tail
    shape = np.clip(np.sin(np.pi * np.minimum(s / 0.30, 1.0) / 2.0), 0.0, 1.0) ** 0.6
    shape = shape * (1.0 - 0.72 * (np.clip(s - 0.40, 0.0, None) / 0.60) ** 1.2)
    g["fuse_x"] = xm
    g["fuse_dx"] = dx
    g["fuse_width"] = p.fuse_max_width_m * shape
    g["fuse_height"] = p.fuse_max_height_m * shape
    return g


def _logistic(x):
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def dip_window(alpha, params):
    """Smooth window (0..1) in the local angle between ``cn_dip_start`` and ``cn_dip_end``:
    logistic edges in sin^2 alpha, so it is even and pi-periodic in alpha (the same in reverse
    flow at 180 deg - alpha, where the separated branch is symmetric anyway)."""
    p = params
    s2 = np.sin(alpha) ** 2

    def edge(a0):
        return (s2 - np.sin(a0) ** 2) / (np.sin(2.0 * a0) * p.cn_dip_width_rad)

    return _logistic(edge(p.cn_dip_start_rad)) * _logistic(-edge(p.cn_dip_end_rad))


def section_coefficients(alpha, delta, lift_slope, alpha_stall, tau, kappa, params,
                         stall_width=None, dip=0.0):
    """Section normal force, chordwise force (positive towards the leading edge) and
    centre-of-pressure position (fraction of chord from the leading edge).

    ``alpha`` is the local angle of attack (any real value, 2*pi periodic), ``delta`` the
    local flap deflection (positive increases the normal force). ``dip`` (0 or 1 per strip)
    switches on the post-stall normal-force dip (:func:`dip_window`, wing sections).
    """
    p = params
    width = p.wing_stall_width_rad if stall_width is None else stall_width
    a_att = alpha + tau * delta
    a_sep = alpha + kappa * delta
    s2 = np.sin(a_att) ** 2
    s2s = np.sin(alpha_stall) ** 2
    w = _logistic((s2s - s2) / (np.sin(2.0 * alpha_stall) * width))  # 1 attached, 0 separated
    sin_att = np.sin(a_att)
    cn_att = lift_slope * sin_att
    ct_att = p.suction_eff * lift_slope * sin_att**2 * np.cos(a_att)
    sin_sep = np.sin(a_sep)
    cn_sep = p.cn_sep_amp * sin_sep * (sin_sep**2 + p.cn_sep_eps**2) ** (-0.5 * p.cn_sep_power)
    cn_sep = cn_sep * (1.0 + p.cn_sep_eps**2) ** (0.5 * p.cn_sep_power)  # =amp at 90 deg
    if p.cn_dip_amp != 0.0:
        cn_sep = cn_sep * (1.0 + p.cn_dip_amp * dip * dip_window(a_sep, p))
    s2c = np.sin(p.ct_sep_alpha_rad) ** 2
    ct_sep = p.ct_sep_amp * np.cos(a_sep) * _logistic(
        (s2c - sin_sep**2) / (np.sin(2.0 * p.ct_sep_alpha_rad) * p.ct_sep_width_rad))
    cn = w * cn_att + (1.0 - w) * cn_sep
    ct = w * ct_att + (1.0 - w) * ct_sep - p.cd0_section * np.cos(alpha)
    xcp = w * 0.25 + (1.0 - w) * (0.5 - 0.25 * np.cos(alpha))
    return cn, ct, xcp


def _asarray(x):
    return np.asarray(x, dtype=float)


def body_coefficients(params: StripParameters, alpha, beta, p_hat, q_hat, r_hat, de, dr, da):
    """Body-axis coefficients (Cx, Cy, Cz, Cl, Cm, Cn), shape ``broadcast(...) + (6,)``.

    alpha, beta, de, dr, da in rad; p_hat = p b/2V, q_hat = q cbar/2V, r_hat = r b/2V.
    Cx, Cy, Cz positive fwd/stbd/down on q S; Cl, Cn on q S b, Cm on q S cbar, about the c.g.
    """
    pr = params
    g = strip_geometry(pr)
    alpha, beta, p_hat, q_hat, r_hat, de, dr, da = np.broadcast_arrays(
        *[_asarray(v) for v in (alpha, beta, p_hat, q_hat, r_hat, de, dr, da)])
    shape = alpha.shape
    b, c = pr.b_m, pr.cbar_m
    # velocity of the c.g. through the air (V = 1) and body rates in V = 1 units
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    v = np.stack([ca * cb, sb, sa * cb], axis=-1)              # (...,3)
    w = np.stack([2 * p_hat / b, 2 * q_hat / c, 2 * r_hat / b], axis=-1)

    # ---- lifting strips ------------------------------------------------------------
    r = g["r"]                                                 # (N,3)
    u = v[..., None, :] + np.cross(w[..., None, :], r)         # (...,N,3)
    ut = np.einsum("...nk,nk->...n", u, g["et"])
    un = np.einsum("...nk,nk->...n", u, g["en"])
    q_loc = ut**2 + un**2                                      # in-plane dynamic pressure / q_inf
    alpha_geo = np.arctan2(-un, ut)  # incidence is in the rotated section axes
    # downwash at the tail from the body angle of attack (wing attached flow)
    a_w = alpha[..., None] + pr.incidence_rad
    s2s = np.sin(pr.wing_alpha_stall_rad) ** 2
    w_att = _logistic((s2s - np.sin(a_w) ** 2) /
                      (np.sin(2 * pr.wing_alpha_stall_rad) * pr.wing_stall_width_rad))
    eps = pr.downwash_gain * np.sin(a_w) * w_att
    alpha_loc = alpha_geo - g["downwash"] * eps
    delta = g["ke"] * de[..., None] + g["kr"] * dr[..., None] + g["ka"] * da[..., None]
    cn, ct, xcp = section_coefficients(alpha_loc, delta, g["lift_slope"], g["alpha_stall"],
                                       g["tau"], g["kappa"], pr, dip=g["dip"])
    # tailplane wake on the lower fin at positive high alpha
    wake = _logistic((sa - np.sin(pr.fin_shield_alpha_rad))
                     / (pr.fin_shield_width_rad * np.cos(pr.fin_shield_alpha_rad)))
    eta = g["eta"] * (1.0 - pr.fin_shield_depth * g["shield"] * wake[..., None])
    if pr.tail_wake_depth != 0.0:
        below = _logistic((np.sin(pr.tail_wake_alpha_end_rad) - sa)
                          / (pr.tail_wake_width_rad * np.cos(pr.tail_wake_alpha_end_rad)))
        loss = pr.tail_wake_depth * (1.0 - w_att[..., 0]) * below  # (...,)
        eta = eta * (1.0 - g["downwash"] * loss[..., None])
    scale = eta * q_loc * g["chord"] * g["width"] / pr.S_m2     # (...,N)
    f = scale[..., None] * (cn[..., None] * g["en"] + ct[..., None] * g["et"])  # (...,N,3)
    r_cp = r - ((xcp - 0.25) * g["chord"])[..., None] * g["et"]
    mom = np.cross(r_cp, f)
    F = f.sum(axis=-2)
    M = mom.sum(axis=-2)

    # ---- fuselage cross-flow ---------------------------------------------------------
    x = g["fuse_x"]
    uy = v[..., 1:2] + w[..., 2:3] * x                         # v + r x
    uz = v[..., 2:3] - w[..., 1:2] * x                         # w - q x
    uc = np.sqrt(uy**2 + uz**2 + 1e-6)
    fy = -pr.fuse_cd_lateral * g["fuse_height"] * g["fuse_dx"] * uy * uc / pr.S_m2
    fz = -pr.fuse_cd_vertical * g["fuse_width"] * g["fuse_dx"] * uz * uc / pr.S_m2
    Fy_f = fy.sum(axis=-1)
    Fz_f = fz.sum(axis=-1)
    My_f = -(x * fz).sum(axis=-1)
    Mz_f = (x * fy).sum(axis=-1)
    Fx_f = -pr.fuse_cd0 * v[..., 0]

    out = np.empty(shape + (6,))
    out[..., 0] = F[..., 0] + Fx_f
    out[..., 1] = F[..., 1] + Fy_f + pr.asym_Cy
    out[..., 2] = F[..., 2] + Fz_f
    out[..., 3] = M[..., 0] / b + pr.asym_Cl
    out[..., 4] = (M[..., 1] + My_f) / c
    out[..., 5] = (M[..., 2] + Mz_f) / b + pr.asym_Cn
    return out


def rotary_rates(alpha, beta, omega_star, params: StripParameters):
    """Non-dimensional body rates (p_hat, q_hat, r_hat) of rotation Omega about the velocity."""
    alpha, beta, omega_star = np.broadcast_arrays(_asarray(alpha), _asarray(beta),
                                                  _asarray(omega_star))
    # Omega = 2 V Om*/b; p_hat = p b/2V = Om* cos a cos b; q_hat = q cbar/2V = Om* (cbar/b) sin b
    p_hat = omega_star * np.cos(alpha) * np.cos(beta)
    q_hat = omega_star * np.sin(beta) * params.cbar_m / params.b_m
    r_hat = omega_star * np.sin(alpha) * np.cos(beta)
    return p_hat, q_hat, r_hat


def rotary_coefficients(params: StripParameters, de, dr, da, beta, alpha, omega_star):
    """Rotary-balance coefficients: body_coefficients with body rates Omega * x_w."""
    ph, qh, rh = rotary_rates(alpha, beta, omega_star, params)
    return body_coefficients(params, alpha, beta, ph, qh, rh, de, dr, da)


def damping_matrix(params: StripParameters, alpha, omega_star, step=1e-3):
    """Small-disturbance derivatives d(Cl, Cm, Cn)/d(p0_hat, q0_hat, r0_hat), shape (...,3,3).

    Central finite differences about the rotary state (beta = 0, neutral controls), the
    disturbance rates non-dimensionalised as p0 b/2V, q0 cbar/2V, r0 b/2V.
    """
    alpha, omega_star = np.broadcast_arrays(_asarray(alpha), _asarray(omega_star))
    ph, qh, rh = rotary_rates(alpha, 0.0, omega_star, params)
    base = np.stack([ph, qh, rh], axis=0)
    out = np.empty(alpha.shape + (3, 3))
    for j in range(3):
        d = np.zeros((3,) + (1,) * alpha.ndim)
        d[j] = step
        hi = base + d
        lo = base - d
        ch = body_coefficients(params, alpha, 0.0, hi[0], hi[1], hi[2], 0.0, 0.0, 0.0)
        cl = body_coefficients(params, alpha, 0.0, lo[0], lo[1], lo[2], 0.0, 0.0, 0.0)
        out[..., :, j] = (ch[..., 3:6] - cl[..., 3:6]) / (2.0 * step)
    return out
