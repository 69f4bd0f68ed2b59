"""Propagation of table uncertainty to the spin modes: first order and Monte Carlo.

First order: sigma_q^2 = sum over fields of g^T K g, g the node-value derivatives of quantity q
(:mod:`.sensitivity`), K the field covariance (:mod:`.model`).

Monte Carlo: each draw perturbs every table by smooth random fields, maps the node values to the
parametric model's coefficients (no rebuild) and re-trims every nominal mode by Newton from its
nominal trim. A mode *persists* in a draw when the re-trim converges (scaled residual <= 1e-9)
to a point within ``PERSIST_ALPHA`` of the nominal alpha with the same sign of Omega; its
stability is the sign of the least-damped eigenvalue of the full dynamics there. Draws run in
chunks on any ``concurrent.futures`` executor (a process pool or a Dask cluster's executor, as
the atlas); every draw has its own seed, so results do not depend on the chunking.
"""

from __future__ import annotations

import concurrent.futures as cf
import time

import casadi as ca
import numpy as np

from ..errors import SpinOcpError
from ..units import DEG
from .sensitivity import QUANTITY_NAMES

PERSIST_ALPHA = 10 * DEG  #: a re-trim further than this from the nominal alpha is another mode


def progress_bar(iterable, total, desc):
    """Progress display of long loops (spin_ocp.progress: a bar on a terminal, quiet otherwise)."""
    from ..progress import progress

    return progress(iterable, total=total, desc=desc)


def first_order_sigma(sampler, sens):
    """dict quantity -> first-order 1-sigma (SI) of one :class:`~.sensitivity.ModeSensitivity`."""
    return {q: float(np.sqrt(max(sampler.first_order_variance(sens.of(q)), 0.0))) for q in QUANTITY_NAMES}


def _run_draws(engine, sampler, nominal, u, altitude_m, seeds):
    """Re-trim every nominal mode for each seed; array (n_seeds, n_modes, n_quantities + 2):
    quantities (SI), persisted (0/1), stable (0/1); NaN quantities where the mode is lost."""
    out = np.full((len(seeds), len(nominal), len(QUANTITY_NAMES) + 2), np.nan)
    for i, seed in enumerate(seeds):
        rng = np.random.default_rng(seed)
        p = ca.DM(engine.tables.parameters(sampler.draw(rng)))
        for j, (z0, lam0) in enumerate(nominal):
            out[i, j, -2:] = 0.0
            try:
                z, _ = engine.retrim(z0, u, altitude_m, p)
            except SpinOcpError:
                continue
            if abs(z[1] - z0[1]) > PERSIST_ALPHA or np.sign(z[3]) != np.sign(z0[3]) or not np.all(np.isfinite(z)):
                continue
            q, lam = engine.quantities(z, u, altitude_m, p)
            out[i, j, :-2] = [q[n] for n in QUANTITY_NAMES]
            out[i, j, -2:] = (1.0, float(q["eig_re"] < 0.0))
    return out


def mc_chunk(aircraft_ref, model_path, sigma_scale, nominal, u, altitude_m, seeds):
    """One chunk of draws in a worker: builds the parametric model (about 1 s), then re-trims."""
    from ..aircraft import load_aircraft
    from .model import FieldSampler, load_uncertainty_model
    from .sensitivity import SensitivityEngine

    engine = SensitivityEngine(load_aircraft(aircraft_ref))
    sampler = FieldSampler(load_uncertainty_model(model_path, engine.tables).scaled(sigma_scale), engine.tables)
    return _run_draws(engine, sampler, [(np.asarray(z), complex(l)) for z, l in nominal], u, altitude_m, seeds)


def monte_carlo(aircraft_ref, model_path, results, draws, seed=0, executor=None, sigma_scale=1.0,
                chunk=None, progress=True):
    """Monte Carlo over ``draws`` perturbed table sets for the modes of ``results`` (sensitivities).

    ``executor`` None runs in this process; otherwise chunks go to ``executor.submit``. Each chunk
    builds its own model (nothing is cached between calls); ``chunk`` defaults to draws / 8
    (at least 10).
    Returns a dict: 'samples' (draws, modes, quantities + 2), 'wall_time_s'.
    """
    if draws < 1:
        raise SpinOcpError(f"Monte Carlo needs at least 1 draw, got {draws}")
    u, h = np.asarray(results[0].mode.u, float), float(results[0].mode.altitude_m)
    nominal = [(s.z.tolist(), complex(s.eigenvalue)) for s in results]
    seeds = np.random.SeedSequence(seed).generate_state(draws)
    chunk = chunk or max(10, -(-draws // 8))
    chunks = [seeds[i:i + chunk].tolist() for i in range(0, draws, chunk)]
    t0 = time.perf_counter()
    args = (str(aircraft_ref), str(model_path), float(sigma_scale), nominal, u.tolist(), h)
    if executor is None:
        parts = [mc_chunk(*args, c) for c in (progress_bar(chunks, len(chunks), "draws") if progress else chunks)]
    else:
        futs = {executor.submit(mc_chunk, *args, c): k for k, c in enumerate(chunks)}
        done = {}
        it = cf.as_completed(futs)
        for fut in (progress_bar(it, len(futs), "draws") if progress else it):
            done[futs[fut]] = fut.result()
        parts = [done[k] for k in range(len(chunks))]
    return {"samples": np.concatenate(parts), "wall_time_s": time.perf_counter() - t0}


def mc_statistics(samples):
    """Per mode: persisted and stable fractions, mean and sigma of each quantity over persisting draws."""
    out = []
    for j in range(samples.shape[1]):
        s = samples[:, j]
        keep = s[:, -2] == 1.0
        q = s[keep, :-2]
        out.append({"persist_fraction": float(keep.mean()),
                    "stable_fraction": float((s[:, -1] == 1.0).mean()),
                    "stable_fraction_of_persisting": float(s[keep, -1].mean()) if keep.any() else float("nan"),
                    "mean": {n: float(np.mean(q[:, k])) if keep.sum() else float("nan") for k, n in enumerate(QUANTITY_NAMES)},
                    "sigma": {n: float(np.std(q[:, k], ddof=1)) if keep.sum() > 1 else float("nan")
                              for k, n in enumerate(QUANTITY_NAMES)}})
    return out
