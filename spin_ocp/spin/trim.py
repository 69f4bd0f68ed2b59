"""Full 6-DOF steady-spin trim (REFERENCE.md section 4, phase 2), the well-posed 6x6 form.

Unknowns z = (V, alpha, beta, Omega, theta, phi); body rate omega_B = Omega k_B with
k_B = (-sin theta, sin phi cos theta, cos phi cos theta) (the spin axis is vertical), heading
psi = 0 (ignorable), controls, thrust and altitude fixed (density frozen: quasi-steady).
Residual: (Vdot, alpha-dot, beta-dot, pdot, qdot, rdot) of ``SpinModel.steady_f`` (alpha-dot = 0
seen by the aerodynamics) at the state built from z, scaled to O(1):

    (Vdot, V alpha-dot, V beta-dot) / g          (specific force imbalance, in g)
    I @ omega-dot / (m g L), L = (b, cbar, b)    (moment imbalance per weight x length)

The square system is solved by Ipopt (zero objective, six equality constraints, exact
Jacobian from CasADi, sign of Omega fixed by its bounds), then polished by Newton steps on the
square system until the scaled residual is <= 1e-12 (accepted if <= 1e-9).

Ipopt's Hessian of the Lagrangian (``hessian``): a single trim from a guess uses its
limited-memory (L-BFGS) approximation with the monotone barrier update. With a zero objective
that Hessian is only sum(lambda_i d2g_i) and the multipliers vanish at the solution, so the
tables' exact second derivatives (most of a solve's time and of its compiled C) buy no accuracy:
from 50 random starts around the flat spin both succeed as often (49 and 48 of 50) and the
quasi-Newton solve is about 1.5 times faster (compiled, `bench/run_all.py`). The multi-start mode search
(:class:`~spin_ocp.spin.modes.ModeFinder`) keeps the exact Hessian: it finds every mode from
the same starts, where the quasi-Newton solve missed a mode near a fold (the steep 17.6 deg mode
of the Table-1 controls on the v2 tables).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import SpinOcpError, TrimError
from ..frames import gravity_direction_body, quaternion_from_euler
from ..units import DEG, G0, rad2deg

RESIDUAL_TOL = 1e-9  #: accepted scaled residual norm of a spin mode
#: C flags of the trim library unless $SPIN_OCP_CFLAGS is set: its Functions run once per point of a
#: continuation (corrector, stability Jacobian) and per Newton step. At -O3 they took about 0.6 of
#: their -O1 time (-O2: 0.8) with bit-for-bit the same results; the one-off compile took 54 s of CPU
#: instead of 20 s (-O2: 36 s)
TRIM_CFLAGS = ("-O3",)
#: Ipopt Hessian of the Lagrangian -> its barrier update (see the module notes)
HESSIANS = {"limited-memory": "monotone", "exact": "adaptive"}
_POLISH_TOL = 1e-12


def pro_spin_sign(dr):
    """Sign of Omega of the spin the rudder drives (the pro-spin direction): -sign(dr), +1 at dr = 0.

    Convention (REFERENCE.md section 2): dr < 0 is (full) starboard rudder, which drives a
    starboard spin, Omega > 0 (clockwise seen from above); dr > 0 drives a port spin, Omega < 0.
    """
    return -1.0 if dr > 0 else 1.0


def spin_axis_body(theta, phi, lib=ca):
    """k_B, the vertical (NED down) unit vector in body axes (``frames.gravity_direction_body``)."""
    return gravity_direction_body(phi, theta, lib)


def state_from_spin(z, altitude):
    """13-state vector (CasADi) of the steady spin z = (V, alpha, beta, Omega, theta, phi), psi = 0."""
    V, al, be, Om, th, ph = (z[i] for i in range(6))
    k = spin_axis_body(th, ph)
    return ca.vertcat(V, al, be, Om * k[0], Om * k[1], Om * k[2], quaternion_from_euler(ph, th, 0.0),
                      0.0, 0.0, altitude)


def residual_scales(aircraft):
    """Row scaling of the residual (see module docstring), as a numpy vector of 6."""
    m, g = aircraft.mass.mass_kg, aircraft.geometry
    return np.array([1 / G0, 1 / G0, 1 / G0, 1 / (m * G0 * g.b_m), 1 / (m * G0 * g.cbar_m), 1 / (m * G0 * g.b_m)])


def spin_residual_function(model) -> ca.Function:
    """``spin_residual(z[6], u[4], altitude[1]) -> res[6]``, the scaled steady-spin residual.

    The C code generator exports exactly this Function (name and signature are fixed).
    """
    z, u, h = ca.MX.sym("z", 6), ca.MX.sym("u", 4), ca.MX.sym("altitude", 1)
    xdot = model.steady_f()(state_from_spin(z, h), u)
    V = z[0]
    inertia = ca.DM(model.aircraft.mass.inertia)
    sc = residual_scales(model.aircraft)
    res = ca.vertcat(xdot[0] * sc[0], V * xdot[1] * sc[1], V * xdot[2] * sc[2],
                     ca.diag(ca.DM(sc[3:])) @ (inertia @ xdot[3:6]))
    return ca.Function("spin_residual", [z, u, h], [res], ["z", "u", "altitude"], ["res"])


CORRECTOR_STEPS = 3  #: Newton steps of :func:`continuation_corrector` in one call
CORRECTOR_TOL = 1e-12  #: bordered residual norm at which the corrector's iterate has converged


def continuation_corrector(jac_along, steps=CORRECTOR_STEPS) -> ca.Function:
    """``spin_corrector(w_pred, t, u, altitude, e, scale) -> (w, res, J, norms, t_next)``: Newton
    steps on the bordered system [res(w); t . (w - w_pred)] = 0 of pseudo-arclength continuation,
    in one call.

    ``w`` = (z, mu) / ``scale`` (7), ``mu`` the control along unit direction ``e`` (4) that
    replaces that control of ``u``; ``t`` the unit tangent (7). From ``w_pred``, up to ``steps``
    Newton steps: a step from an iterate whose bordered residual norm is already below
    ``CORRECTOR_TOL`` is skipped (a CasADi switch: that iterate is kept and its norm repeated, and
    no Jacobian is evaluated for it). Returns the last iterate, the residual and the 6x7 Jacobian
    (scaled w) there, the bordered residual norm at every iterate (``steps`` + 1), so that the
    caller can tell where it converged and go on from the last iterate if it did not, and the unit
    tangent there: the null vector of J oriented along ``t`` (the solution of
    [J; t'] x = (0, ..., 0, 1), normalised)."""
    wp, t, e, sc = ca.MX.sym("w_pred", 7), ca.MX.sym("t", 7), ca.MX.sym("e", 4), ca.MX.sym("scale", 7)
    u, h = ca.MX.sym("u", 4), ca.MX.sym("altitude", 1)

    def at(w):  # residual, Jacobian (scaled w) and bordered residual norm at w
        wphys = w * sc
        res, jz, jmu = jac_along(wphys[:6], u + e * (wphys[6] - ca.dot(e, u)), h, e)
        J = ca.horzcat(ca.mtimes(jz, ca.diag(sc[:6])), jmu * sc[6])
        G = ca.vertcat(res, ca.dot(t, w - wp))
        return res, J, G, ca.norm_2(G)

    w, res, J, G = ca.MX.sym("w", 7), ca.MX.sym("res", 6), ca.MX.sym("J", 6, 7), ca.MX.sym("G", 7)
    ins = [w, res, J, G, wp, t, u, h, e, sc]
    w_new = w - ca.solve(ca.vertcat(J, t.T), G)
    step = ca.Function("spin_corrector_step", ins, [w_new, *at(w_new)])
    keep = ca.Function("spin_corrector_keep", ins, [w, res, J, G, ca.norm_2(G)])
    maybe_step = ca.Function.if_else("spin_corrector_maybe_step", keep, step)
    w = wp
    res, J, G, norm = at(w)
    norms = [norm]
    for i in range(steps):
        args = [w, res, J, G, wp, t, u, h, e, sc]
        w, res, J, G, norm = step(*args) if i == 0 else maybe_step(norm < CORRECTOR_TOL, *args)
        norms.append(norm)
    x = ca.solve(ca.vertcat(J, t.T), ca.DM([0, 0, 0, 0, 0, 0, 1]))
    return ca.Function("spin_corrector", [wp, t, u, h, e, sc], [w, res, J, ca.vertcat(*norms), x / ca.norm_2(x)],
                       ["w_pred", "t", "u", "altitude", "e", "scale"], ["w", "res", "J", "norms", "t_next"])


class BufferedFunction:
    """A CasADi Function evaluated on bound numpy buffers (``Function.buffer``), without the
    argument conversion of an ordinary call (tens of microseconds: more than a compiled
    residual costs). Inputs must be dense. ``args`` are the bound input arrays;
    ``f(*values)`` sets the first ``len(values)`` inputs (the others keep their values),
    evaluates and returns the outputs as dense column-major vectors that the next call
    overwrites (copy what is kept). One per thread: the buffers are its memory."""

    def __init__(self, f):
        self._buf, self._eval = f.buffer()
        self.name = f.name()
        self.args, self._out = [], []
        for i in range(f.n_in()):
            sp = f.sparsity_in(i)
            if not sp.is_dense():
                raise SpinOcpError(f"{self.name}: input {i} is not dense")
            self.args.append(np.zeros(sp.nnz()))
            self._buf.set_arg(i, memoryview(self.args[-1]))
        for i in range(f.n_out()):
            sp = f.sparsity_out(i)
            nz = np.zeros(sp.nnz())
            self._buf.set_res(i, memoryview(nz))
            # dense output: returned as it is; sparse: scattered into a dense vector
            self._out.append((nz, None, None) if sp.is_dense() else (nz, np.zeros(sp.numel()), np.array(sp.find())))
        self.dense = [d if d is not None else nz for nz, d, _ in self._out]

    def set(self, *values):
        """Set the first ``len(values)`` inputs without evaluating."""
        for a, v in zip(self.args, values):
            a[:] = v

    def __call__(self, *values):
        self.set(*values)
        self._eval()
        if self._buf.ret() != 0:
            raise SpinOcpError(f"{self.name}: evaluation failed (return code {self._buf.ret()})")
        for nz, d, where in self._out:
            if d is not None:
                d[where] = nz
        return self.dense


class SpinTrimmer:
    """CasADi objects of the spin trim of one model (built once, reused over many solves).

    Holds the residual Function, its Jacobians and one Ipopt solver (controls and altitude are
    its parameters, the sign of Omega is set by the bounds), compiled from cached C when
    ``compile`` allows (:func:`spin_ocp.compiled.build_nlpsol`, at :data:`TRIM_CFLAGS`); ``hessian`` is Ipopt's Hessian of
    the Lagrangian ("limited-memory" or "exact", see the module notes). ``extra`` Functions (e.g. the
    stability Jacobian of :class:`~spin_ocp.spin.modes.ModeFinder`) go into the same library and
    come back in ``functions`` by name. ``say(message)`` hears the compile's progress (default:
    standard error). Build one per model and process; never pickle it (CasADi Functions do not
    travel between processes).
    """

    def __init__(self, model, ipopt_options=None, compile=None, extra=(), hessian="limited-memory", say=None):
        from ..compile_cache import default_flags
        from ..compiled import build_nlpsol

        self.model = model
        residual = spin_residual_function(model)
        z, u, h = ca.MX.sym("z", 6), ca.MX.sym("u", 4), ca.MX.sym("h", 1)
        r = residual(z, u, h)
        jz = ca.jacobian(r, z)
        jacobian = ca.Function("spin_residual_jac", [z, u, h], [r, jz, ca.jacobian(r, u)])
        newton_step = ca.Function("spin_residual_newton", [z, u, h], [r, jz])
        e = ca.MX.sym("e", 4)  # a control direction: continuation needs dres/du along one control only
        # dres/dz and dres/du @ e in one forward sweep of 7 directions (the z unit vectors and e):
        # the same derivatives as jacobian(r, z) and jtimes(r, u, e), with one pass through the tables
        seeds = ca.blockcat([[ca.MX.eye(6), ca.MX(6, 1)], [ca.MX(4, 6), e]])
        j7 = ca.jtimes(r, ca.vertcat(z, u), seeds)
        jac_along = ca.Function("spin_residual_jac_along", [z, u, h, e], [r, j7[:, :6], j7[:, 6]])
        corrector = continuation_corrector(jac_along)
        p = ca.vertcat(u, h)
        nlp = {"x": z, "p": p, "f": 0.0 * z[0], "g": r}
        if hessian not in HESSIANS:
            from ..errors import InputError

            raise InputError(f"hessian = {hessian!r}: unknown; allowed: {sorted(HESSIANS)}")
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.tol": 1e-12, "ipopt.constr_viol_tol": 1e-11, "ipopt.max_iter": 100,
                "ipopt.hessian_approximation": hessian, "ipopt.mu_strategy": HESSIANS[hessian],
                "ipopt.nlp_scaling_method": "none", "error_on_fail": False}
        opts.update(ipopt_options or {})
        told = {} if say is None else {"say": say}
        self.build = build_nlpsol("spin_trim", nlp, opts, compile=compile, auto_compiles=False,
                                  flags=default_flags(TRIM_CFLAGS),
                                  extra=[residual, jacobian, newton_step, jac_along, corrector, *extra], **told)
        self.solver = self.build.solver
        #: name -> Function, compiled with the solver when it is (Newton polish, continuation, extra)
        self.functions = self.build.functions
        self.residual = self.functions["spin_residual"]
        self.jacobian = self.functions["spin_residual_jac"]
        self._newton_step = self.functions["spin_residual_newton"]
        #: (z, u, h, e) -> (res, dres/dz, dres/du @ e): the Jacobian along one control direction e
        self.jacobian_along = self.functions["spin_residual_jac_along"]
        #: the pseudo-arclength corrector of a continuation point (:func:`continuation_corrector`)
        self.corrector = self.functions["spin_corrector"]

    def bounds(self, sign):
        """Box of (V, alpha, beta, Omega, theta, phi) for a spin of the given sign of Omega."""
        lo = np.array([5.0, -5 * DEG, -45 * DEG, 1e-3, -89.5 * DEG, -89.5 * DEG])
        hi = np.array([250.0, 95 * DEG, 45 * DEG, 15.0, 89.5 * DEG, 89.5 * DEG])
        if sign < 0:
            lo[3], hi[3] = -15.0, -1e-3
        return lo, hi

    def newton(self, z, u, h, max_steps=8):
        """Newton polish on the square system; returns (z, residual norm, accepted steps).

        Stops when the scaled residual is <= 1e-12, after ``max_steps`` accepted steps, or at the
        first step that does not decrease the residual (that step is rejected and not counted).
        """
        step = BufferedFunction(self._newton_step)

        def at(z):  # residual and Jacobian (copies: the buffers are reused)
            r, J = step(z)
            return r.copy(), J.reshape(6, 6).T.copy()

        z = np.array(z, float)
        step.set(z, np.asarray(u, float), float(np.asarray(h, float).ravel()[0]))  # binds u, h
        r, J = at(z)
        n = 0
        while n < max_steps and np.linalg.norm(r) > _POLISH_TOL:
            try:
                dz = np.linalg.solve(J, -r)
            except np.linalg.LinAlgError:
                break
            z_new = z + dz
            r_new, J_new = at(z_new)
            if np.linalg.norm(r_new) >= np.linalg.norm(r):
                break  # rejected: not an iteration
            z, r, J = z_new, r_new, J_new
            n += 1
        return z, float(np.linalg.norm(r)), n

    def solve(self, u, altitude_m, guess, sign=None):
        """Solve from ``guess`` (6); returns (z, residual norm, iterations, solve time, status)."""
        u = np.asarray(u, float).ravel()
        if u.size == 3:
            u = np.append(u, 0.0)
        guess = np.asarray(guess, float).ravel()
        sign = float(np.sign(guess[3])) if sign is None else float(np.sign(sign))
        lo, hi = self.bounds(sign)
        x0 = np.clip(guess, lo + 1e-9, hi - 1e-9)
        t0 = time.perf_counter()
        sol = self.solver(x0=x0, p=np.append(u, altitude_m), lbx=lo, ubx=hi, lbg=0.0, ubg=0.0)
        stats = self.solver.stats()
        z = np.asarray(sol["x"], float).ravel()
        z, res, nsteps = self.newton(z, u, altitude_m)
        dt = time.perf_counter() - t0
        iters = int(stats.get("iter_count", 0)) + nsteps
        inside = bool(np.all(z >= lo - 1e-9) and np.all(z <= hi + 1e-9))
        return z, res, iters, dt, stats.get("return_status", "?"), inside


@dataclass
class SpinMode:
    """A steady spin: the trim point, what produced it, and (after ``modes``) its stability. SI/rad."""

    z: np.ndarray            #: (V, alpha, beta, Omega, theta, phi)
    u: np.ndarray            #: (de, dr, da, thrust)
    altitude_m: float
    x: np.ndarray            #: 13-state vector (psi = 0, position 0), for simulation
    V: float
    alpha: float
    beta: float
    Omega: float
    theta: float
    phi: float
    p: float
    q: float
    r: float
    sigma: float
    Rs: float
    gamma: float
    omega_star: float
    descent_rate: float
    period: float
    residual_norm: float
    iterations: int
    solve_time: float
    status: str = ""
    eigenvalues: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))
    stable: bool | None = None
    modes_info: list = field(default_factory=list)  #: per eigen-mode: frequency, damping ratio
    source: str = ""

    def to_json(self):
        d = rad2deg
        return {"alpha_deg": d(self.alpha), "omega_star": self.omega_star, "V_mps": self.V,
                "beta_deg": d(self.beta), "Rs_m": self.Rs, "theta_deg": d(self.theta), "phi_deg": d(self.phi),
                "p_radps": self.p, "q_radps": self.q, "r_radps": self.r, "Omega_radps": self.Omega,
                "stable": self.stable, "eigenvalues": [{"re": float(e.real), "im": float(e.imag)}
                                                       for e in self.eigenvalues],
                "eigenmodes": self.modes_info,
                "residual_norm": self.residual_norm, "sigma_deg": d(self.sigma), "gamma_deg": d(self.gamma),
                "period_s": self.period, "descent_rate_mps": self.descent_rate, "iterations": self.iterations,
                "solve_time_s": self.solve_time, "status": self.status, "source": self.source,
                "controls": {"de_deg": d(self.u[0]), "dr_deg": d(self.u[1]), "da_deg": d(self.u[2]),
                             "thrust_N": float(self.u[3])},
                "altitude_m": self.altitude_m}


def spin_mode_from_z(model, z, u, altitude_m, residual_norm=float("nan"), iterations=0, solve_time=0.0,
                     status=""):
    """The :class:`SpinMode` outputs of a trim point z (no stability yet)."""
    from ..dynamics import make_state

    z = np.asarray(z, float).ravel()
    u = np.asarray(u, float).ravel()
    V, al, be, Om, th, ph = z
    k = np.array(spin_axis_body(th, ph, np))
    w = Om * k
    v = V * np.array([math.cos(al) * math.cos(be), math.sin(be), math.sin(al) * math.cos(be)])
    sig = math.acos(float(np.clip(k @ v / V, -1.0, 1.0)))  # velocity vs the (downward) spin axis
    b = model.aircraft.geometry.b_m
    x = make_state(V, al, be, *w, phi=ph, theta=th, psi=0.0, altitude=altitude_m)
    return SpinMode(z=z, u=u, altitude_m=float(altitude_m), x=x, V=V, alpha=al, beta=be, Omega=Om, theta=th,
                    phi=ph, p=w[0], q=w[1], r=w[2], sigma=math.copysign(sig, Om), Rs=V * math.sin(sig) / abs(Om),
                    gamma=-(math.pi / 2 - sig), omega_star=Om * b / (2 * V), descent_rate=float(k @ v),
                    period=2 * math.pi / abs(Om), residual_norm=float(residual_norm), iterations=int(iterations),
                    solve_time=float(solve_time), status=str(status))


def spin_trim(model, u, altitude_m, guess, trimmer=None, sign=None) -> SpinMode:
    """Full 6-DOF steady spin at controls ``u`` (rad, thrust N), altitude (m), from ``guess`` (6).

    ``guess`` is (V, alpha, beta, Omega, theta, phi), e.g. ``Phase1Point.guess()``; the sign of
    its Omega is kept. Raises :class:`TrimError` (``closest`` = the best point and its residual)
    when the scaled residual stays above 1e-9 or the answer leaves the physical box.
    """
    trimmer = trimmer or SpinTrimmer(model)
    z, res, iters, dt, status, inside = trimmer.solve(u, altitude_m, guess, sign)
    if not (res <= RESIDUAL_TOL and inside and np.all(np.isfinite(z))):
        closest = {"z": z, "residual_norm": res, "status": status,
                   "alpha_deg": rad2deg(z[1]), "V_mps": z[0], "Omega_radps": z[3]}
        raise TrimError(f"steady spin trim did not converge (Ipopt: {status}; scaled residual {res:.2e} > "
                        f"{RESIDUAL_TOL:g}; alpha {rad2deg(z[1]):.1f} deg, V {z[0]:.1f} m/s, Omega {z[3]:.2f} rad/s); "
                        "start from a phase-1 intersection (spin_ocp.spin.phase1) or use find_spin_modes "
                        "for a multi-start search", closest=closest)
    return spin_mode_from_z(model, z, u, altitude_m, res, iters, dt, status)
