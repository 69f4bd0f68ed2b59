"""Pseudo-arclength continuation of the 6x6 steady-spin system in one control.

Unknowns w = (z, mu): z = (V, alpha, beta, Omega, theta, phi) and the control mu (dr by
default; de or da selectable), scaled as w_s = (V/50, alpha, beta, Omega, theta, phi, mu).
Predictor along the unit tangent t (null vector of the exact 6x7 Jacobian [F_z F_mu], from
CasADi, oriented continuously); corrector: Newton on the bordered system
[F(w); t . (w - w_pred)] = 0. The branch passes turning points (folds in mu) because the arc
length, not mu, parameterises it; a fold shows as a sign change of dmu/ds.

A point costs one call of the corrector Function (:func:`~spin_ocp.spin.trim.continuation_corrector`,
compiled with the trim's library when the mode finder is): up to three Newton steps, the
residual, Jacobian and tangent at the corrected point; only when it has not converged do single
steps follow from Python. The compiled functions (the trim's library, at -O3:
:data:`~spin_ocp.spin.trim.TRIM_CFLAGS`) are called on bound numpy buffers
(:class:`~spin_ocp.spin.trim.BufferedFunction`), not through CasADi's argument conversion; compiled,
the corrector call and the stability Jacobian are about three quarters of a point's time.

Stability at each point from the eigenvalues of the full 8-state dynamics (``modes``: the
Jacobian of ``f8``, one call per point once the branch is done, eigenvalues in one batched
numpy call). Where the number of eigenvalues with positive real part changes, a bifurcation is
marked: a real eigenvalue crossing zero -> "fold/branch", a complex pair crossing -> "Hopf".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConvergenceError
from ..progress import progress as progress_bar
from ..units import rad2deg
from .modes import Z_SCALE, ModeFinder, _same
from .trim import CORRECTOR_STEPS, CORRECTOR_TOL, BufferedFunction, spin_axis_body

PARAM_INDEX = {"de": 0, "dr": 1, "da": 2}
_SCALE = np.append(Z_SCALE, 1.0)  #: scale of w = (z, mu)
_UNIT = np.eye(4)  #: control directions: row k is the direction of control k
_ON_BRANCH_TOL = 1e-4  #: scaled distance below which a mode lies on a computed branch


@dataclass
class Branch:
    """A continued branch: arrays over the points (SI/rad), stability and bifurcation markers."""

    param: str
    mu: np.ndarray
    z: np.ndarray                 #: (n, 6)
    omega_star: np.ndarray
    residual_norm: np.ndarray
    stable: np.ndarray
    max_real: np.ndarray
    eigenvalues: list
    turning_points: list = field(default_factory=list)
    bifurcations: list = field(default_factory=list)
    u: np.ndarray | None = None
    altitude_m: float = 0.0
    stop_reason: str = ""

    def to_json(self):
        d = rad2deg
        return {"param": self.param, f"{self.param}_deg": d(self.mu), "alpha_deg": d(self.z[:, 1]),
                "V_mps": self.z[:, 0], "beta_deg": d(self.z[:, 2]), "Omega_radps": self.z[:, 3],
                "theta_deg": d(self.z[:, 4]), "phi_deg": d(self.z[:, 5]), "omega_star": self.omega_star,
                "residual_norm": self.residual_norm, "stable": self.stable.tolist(), "max_real_eig": self.max_real,
                "eigenvalues": [[{"re": float(e.real), "im": float(e.imag)} for e in ev] for ev in self.eigenvalues],
                "turning_points": self.turning_points, "bifurcations": self.bifurcations,
                "fixed_controls": {"de_deg": d(self.u[0]), "dr_deg": d(self.u[1]), "da_deg": d(self.u[2]),
                                   "thrust_N": float(self.u[3])}, "altitude_m": self.altitude_m, "stop_reason": self.stop_reason}


def _eval(jac, ws, u, h, k):
    """(res(w), 6x7 Jacobian in scaled w) at scaled w = ``ws``; ``jac``: a
    :class:`~spin_ocp.spin.trim.BufferedFunction` of ``SpinTrimmer.jacobian_along`` (one per branch)."""
    w = ws * _SCALE
    uu = u.copy()
    uu[k] = w[6]
    F, Jz, Jmu = jac(w[:6], uu, h, _UNIT[k])
    return F.copy(), np.column_stack([Jz.reshape(6, 6).T * _SCALE[:6], Jmu])


def _compiled_newton(corrector, wp, t):
    """:func:`~spin_ocp.spin.trim.continuation_corrector` from ``wp`` (``corrector``: a
    :class:`~spin_ocp.spin.trim.BufferedFunction` with u, altitude, e and scale bound):
    (w, res, tangent, iteration) where ``iteration`` is the first Newton iterate whose bordered
    residual is below ``CORRECTOR_TOL``, or None (then w is the last iterate and the caller goes
    on with single steps). ``res`` and ``tangent`` are the corrector's buffers: the next call
    overwrites them (the Jacobian it returns is not needed: the tangent comes with it)."""
    w, F, _, norms, t_next = corrector(wp, t)
    it = next((i for i, n in enumerate(norms.tolist()) if n < CORRECTOR_TOL), None)
    return w.copy(), F, t_next, (it if it is not None and np.isfinite(w).all() else None)


def _norm(x):
    """Euclidean norm of a vector (as ``numpy.linalg.norm``, without its overhead)."""
    return math.sqrt(x @ x)


def _tangent(J, prev=None):
    _, _, vt = np.linalg.svd(J)
    t = vt[-1]
    if prev is not None and t @ prev < 0:
        t = -t
    return t


def _eigenvalues(finder, Z, mus, u, h, k):
    """Eigenvalues of the 8-state dynamics at the branch points (``ModeFinder.eigenvalues``: the
    Jacobian of ``f8`` at y = (V, alpha, beta, Omega k_B, theta, phi)), each sorted by decreasing
    real part, then increasing imaginary part."""
    k_b = np.array(spin_axis_body(Z[:, 4], Z[:, 5], np)).T
    Y = np.hstack([Z[:, :3], Z[:, 3:4] * k_b, Z[:, 4:]])
    f8 = BufferedFunction(finder.f8)
    f8.set(Y[0], u, h)
    u_in = f8.args[1]
    A = np.empty((len(Y), 64))  # row i: A of point i, column-major
    for i, (y, mu) in enumerate(zip(Y, mus)):
        u_in[k] = mu
        A[i] = f8(y)[1]
    ev = np.linalg.eigvals(A.reshape(-1, 8, 8).transpose(0, 2, 1))
    return np.take_along_axis(ev, np.lexsort((ev.imag, -ev.real), axis=-1), axis=-1)


def continue_spin(model, u, altitude_m, z0, param="dr", mu_end=0.0, step=0.02, max_step=0.05,
                  min_step=1e-4, max_points=400, finder=None, progress=None, allow_outside_travel=False):
    """Continue a spin trim z0 (at control ``u``) in ``param`` until it reaches ``mu_end`` (rad).

    Starts in the direction of ``mu_end``; stops at ``mu_end`` (the last point is placed on it),
    after ``max_points``, or when the branch leaves the physical box. ``progress(i, mu, alpha)``
    is called per point. Returns a :class:`Branch`. ``u``, ``mu_end`` and the altitude are
    checked first (:mod:`spin_ocp.validation`; :class:`~spin_ocp.errors.InputError`).
    """
    from .. import validation as check

    if param not in PARAM_INDEX:
        raise check.InputError(f"param = {param!r}: unknown control; allowed: {sorted(PARAM_INDEX)}")
    u, _ = check.controls(model.aircraft, u, allow_outside_travel=allow_outside_travel)
    mu_end, _ = check.control(model.aircraft, param, mu_end, "mu_end", allow_outside_travel=allow_outside_travel)
    altitude_m = check.altitude("altitude_m", altitude_m)
    z0 = check.state("z0", z0, n=6)
    finder = finder or ModeFinder(model)
    k = PARAM_INDEX[param]
    mu0 = u[k]
    lo, hi = finder.trimmer.bounds(np.sign(z0[3]))
    mu_lo, mu_hi = model.aero.control_ranges[param]  # the tables do not extend beyond the controls
    # polish the start
    z0, res, _ = finder.trimmer.newton(z0, u, altitude_m)
    if res > 1e-9:
        raise ConvergenceError(f"continuation start is not a spin trim (residual {res:.1e}); "
                               "start from a mode of find_spin_modes")
    w = np.append(z0, mu0) / _SCALE
    jac = BufferedFunction(finder.trimmer.jacobian_along)
    F, J = _eval(jac, w, u, altitude_m, k)
    t = _tangent(J)
    direction = np.sign(mu_end - mu0) or 1.0
    if t[6] * direction < 0:
        t = -t
    pts, ts, resn = [w.copy()], [t.copy()], [res]  # resn: scaled residual norm at each point
    corrector = BufferedFunction(finder.trimmer.corrector)
    corrector.set(w, t, u, altitude_m, _UNIT[k], _SCALE)  # binds u, altitude, e, scale
    h = step
    stop = f"reached max_points = {max_points}"
    while len(pts) < max_points:
        wp = pts[-1] + h * ts[-1]
        wn, F, t_next, it = _compiled_newton(corrector, wp, ts[-1])
        ok = it is not None
        t_next = t_next if ok else None  # the tangent at wn, unless the steps below move wn
        first = CORRECTOR_STEPS if ok or np.isfinite(wn).all() else 0
        wn = wn if first else wp.copy()
        for it in ([] if ok else range(first, 12)):  # on from the last iterate, one step per call
            F, J = _eval(jac, wn, u, altitude_m, k)  # at wn: reused below when wn is accepted
            G = np.append(F, ts[-1] @ (wn - wp))
            if _norm(G) < CORRECTOR_TOL:
                ok = True
                break
            A = np.vstack([J, ts[-1]])
            try:
                wn = wn - np.linalg.solve(A, G)
            except np.linalg.LinAlgError:
                break
        if not ok:
            F, J = _eval(jac, wn, u, altitude_m, k)
            ok = np.linalg.norm(F) < 1e-10
        if not ok or _norm(wn - pts[-1]) > 3 * h:
            h /= 2
            if h < min_step:
                stop = "corrector failed at the minimum step (singular point or steep turn)"
                break
            continue
        zf = wn[:6] * _SCALE[:6]
        if (zf < lo).any() or (zf > hi).any():
            stop = "left the physical box (V, alpha, beta, Omega, theta, phi)"
            break
        # the tangent at wn: from the compiled corrector, or from J, the Jacobian at wn (the last evaluation)
        t = t_next.copy() if t_next is not None else _tangent(J, ts[-1])
        # stop at mu_end or at the control range: place the last point on it (corrector at fixed mu)
        target, mu_new, mu_old = None, float(wn[6]), float(pts[-1][6])
        for cand, why in ((mu_end, "reached the end value"), (mu_lo, "reached the control range"),
                          (mu_hi, "reached the control range")):
            if (mu_new - cand) * (mu_old - cand) < 0 or (mu_new == cand != mu_old):
                target, stop = cand, why
                break
        if target is None and not (mu_lo - 1e-12 <= mu_new <= mu_hi + 1e-12):
            stop = "reached the control range"
            break
        if target is not None:
            mu_end_ = target
            frac = (mu_end_ - pts[-1][6]) / (wn[6] - pts[-1][6])
            zt = pts[-1][:6] + frac * (wn[:6] - pts[-1][:6])
            uu = u.copy()
            uu[k] = mu_end_
            zz, rr, _ = finder.trimmer.newton(zt * _SCALE[:6], uu, altitude_m)
            if rr < 1e-9 and np.linalg.norm(zz / _SCALE[:6] - zt) < 3 * h:
                pts.append(np.append(zz / _SCALE[:6], mu_end_))
                ts.append(t)
                resn.append(rr)
                break
            h /= 2  # the end point did not converge from the interpolated guess: approach it closer
            if h < min_step:
                stop = "could not place the end point on " + stop.split()[-1]
                break
            continue
        pts.append(wn)
        ts.append(t)
        resn.append(_norm(F))
        if progress:
            progress(len(pts), wn[6], zf[1])
        h = min(h * (1.5 if it <= 3 else 1.0), max_step)
    W = np.array(pts) * _SCALE
    mus, Z = W[:, 6], W[:, :6]
    b = model.aircraft.geometry.b_m
    E = _eigenvalues(finder, Z, mus, u, altitude_m, k)  # (n, 8)
    eigs = list(E)
    maxre = E.real.max(axis=1)
    stable = maxre < 0.0
    T = np.array(ts)
    turning = []
    for i in range(1, len(T)):
        if T[i - 1, 6] * T[i, 6] < 0:
            j = i if abs(T[i, 6]) < abs(T[i - 1, 6]) else i - 1
            turning.append({"index": j, f"{param}_deg": float(rad2deg(mus[j])), "alpha_deg": float(rad2deg(Z[j, 1]))})
    bif = []
    # unstable real eigenvalues and unstable eigenvalues of complex pairs, per point
    nr = np.sum((E.real > 0) & (np.abs(E.imag) < 1e-9), axis=1)
    nc = np.sum((E.real > 0) & (np.abs(E.imag) >= 1e-9), axis=1)
    for i in np.flatnonzero((nr[1:] != nr[:-1]) | (nc[1:] != nc[:-1])) + 1:
        i = int(i)
        a, c = eigs[i - 1], eigs[i]
        kind = "Hopf" if nc[i - 1] != nc[i] else "fold/branch"
        fr = maxre[i - 1] / (maxre[i - 1] - maxre[i]) if maxre[i - 1] != maxre[i] else 0.5
        fr = min(max(fr, 0.0), 1.0)
        entry = {"index": i, "type": kind, f"{param}_deg": float(rad2deg(mus[i - 1] + fr * (mus[i] - mus[i - 1]))),
                 "alpha_deg": float(rad2deg(Z[i - 1, 1] + fr * (Z[i, 1] - Z[i - 1, 1]))),
                 "stable_after": bool(stable[i])}
        if kind == "Hopf":
            im = [abs(e.imag) for e in c if e.real > 0 and abs(e.imag) >= 1e-9] or \
                 [abs(e.imag) for e in a if e.real > 0 and abs(e.imag) >= 1e-9]
            entry["frequency_radps"] = float(min(im)) if im else None
        bif.append(entry)
    return Branch(param, mus, Z, Z[:, 3] * b / (2 * Z[:, 0]), np.array(resn), np.array(stable, bool),
                  np.array(maxre), eigs, turning, bif, u, float(altitude_m), stop)


def continue_modes(model, u, altitude_m, modes, param="dr", mu_end=0.0, progress=None, finder=None, **kwargs):
    """Continue every mode of ``modes`` (e.g. from ``find_spin_modes`` at ``u``) in ``param`` to ``mu_end``.

    A mode that already lies on a branch computed from an earlier mode (scaled distance to one of
    its points, ``modes._same``, below 1e-4) is skipped. ``progress(message)`` (e.g. ``print``)
    receives one line per mode, every tenth point and a summary per branch; a progress bar
    (:func:`spin_ocp.progress.progress`) counts the points of each branch. Further keyword
    arguments go to :func:`continue_spin`. Returns the list of :class:`Branch`.
    """
    finder = finder or ModeFinder(model)
    say = progress or (lambda msg: None)
    branches = []
    for m in modes:
        if any(_same(m.z, b.z, _ON_BRANCH_TOL) for b in branches):
            say(f"  mode alpha {rad2deg(m.alpha):.1f} deg lies on an earlier branch")
            continue

        say(f"  branch from alpha {rad2deg(m.alpha):.1f} deg ({'stable' if m.stable else 'unstable'})")
        with progress_bar(desc=f"branch from alpha {rad2deg(m.alpha):.1f} deg", unit="point") as bar:
            def point(i, mu, alpha):
                bar.update(1)
                bar.set_postfix_str(f"{param} {rad2deg(mu):+.2f} deg, alpha {rad2deg(alpha):.1f} deg")
                if i % 10 == 0:
                    bar.echo(say, f"    point {i}: {param} {rad2deg(mu):+.2f} deg, alpha {rad2deg(alpha):.1f} deg")

            br = continue_spin(model, u, altitude_m, m.z, param, mu_end, finder=finder, progress=point, **kwargs)
        branches.append(br)
        say(f"    {len(br.mu)} points, {param} {rad2deg(br.mu[0]):+.2f} -> {rad2deg(br.mu[-1]):+.2f} deg; "
            f"turning points {[round(t[f'{param}_deg'], 2) for t in br.turning_points]}; "
            f"bifurcations {[(b['type'], round(b[f'{param}_deg'], 2)) for b in br.bifurcations]}")
    return branches
