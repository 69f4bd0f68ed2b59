"""Spin-mode atlas: ``find_spin_modes`` over a grid of control settings, through any executor.

Each cell runs in a worker that rebuilds the model from the aircraft name or folder (CasADi
Functions are never pickled). By default the cells go to a local process pool (2 workers,
'spawn' start) whose workers each build the model once and take cells from a queue until it is
empty. With a compiled mode finder, the first worker to miss the on-disk cache compiles the
library while the others wait for it (the cache's build lock), and its progress comes back
through the queue. Any other executor with the ``concurrent.futures`` interface, e.g. a Dask
cluster's ``dask.distributed.Client(address).get_executor()`` when a scheduler address is given,
gets the cells in batches (:func:`batches`, the model built once per batch).
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import multiprocessing
import queue
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from ..progress import progress as progress_bar
from ..units import deg2rad, rad2deg
from .modes import DEFAULT_ALTITUDE_M

MESSAGE = "message"  #: the key of a worker's progress line on the results queue (cells have (i, j) keys)


def _model_and_finder(aircraft_ref, compile, say=None):
    """(model, mode finder, build time s) of one worker; ``say`` hears a compile's progress."""
    from ..aircraft import load_aircraft
    from ..dynamics import SpinModel
    from .modes import ModeFinder

    t0 = time.perf_counter()
    model = SpinModel(load_aircraft(aircraft_ref))
    return model, ModeFinder(model, compile=compile, say=say), time.perf_counter() - t0


def _one_cell(model, finder, control, altitude_m, both_signs, allow_outside_travel):
    """One cell's modes as a JSON-ready dict (no CasADi objects), with its wall time."""
    from ..solver_output import casadi_messages_hidden
    from .modes import find_spin_modes

    de, dr, da = control
    t0 = time.perf_counter()
    with casadi_messages_hidden():
        modes = find_spin_modes(model, [de, dr, da, 0.0], altitude_m, both_signs=both_signs, finder=finder,
                                allow_outside_travel=allow_outside_travel)
    return {"de_deg": rad2deg(de), "dr_deg": rad2deg(dr), "da_deg": rad2deg(da),
            "modes": [m.to_json() for m in modes], "wall_time_s": time.perf_counter() - t0}


def atlas_cells(aircraft_ref, controls, altitude_m, both_signs=False, allow_outside_travel=False, compile=None):
    """A batch of cells (runs in a worker): for each (de, dr, da) in ``controls`` (rad), its modes
    as JSON-ready dicts (no CasADi objects). The model and its mode finder are built once per
    batch, which costs more than a cell (about 1 s against 0.6 s on the default aircraft).

    ``compile``: the mode finder's setting (:func:`spin_ocp.compiled.build_nlpsol`); compiled,
    the batch loads the library from the on-disk cache (the caller compiles it first, once).
    CasADi's own messages are kept out of the worker's output (:mod:`spin_ocp.solver_output`)."""
    model, finder, build_s = _model_and_finder(aircraft_ref, compile)
    out = []
    for control in controls:
        out.append(_one_cell(model, finder, control, altitude_m, both_signs, allow_outside_travel))
        out[-1]["wall_time_s"] += build_s
        build_s = 0.0  # the first cell of a batch carries the build
    return out


def atlas_queue_worker(aircraft_ref, todo, done, altitude_m, both_signs=False, allow_outside_travel=False,
                       compile=None):
    """A local worker fed by queues: builds the model and mode finder once, then takes
    ``(key, (de, dr, da))`` items from ``todo`` until ``None`` and puts ``(key, cell)`` on
    ``done`` after each cell (so progress moves per cell and the cells balance over the workers),
    and ``(MESSAGE, text)`` for each line of a compile's progress."""
    model, finder, build_s = _model_and_finder(aircraft_ref, compile, say=lambda text: done.put((MESSAGE, text)))
    while (item := todo.get()) is not None:
        key, control = item
        cell = _one_cell(model, finder, control, altitude_m, both_signs, allow_outside_travel)
        cell["wall_time_s"] += build_s
        build_s = 0.0  # the first cell of a worker carries the build
        done.put((key, cell))


def atlas_cell(aircraft_ref, de, dr, da, altitude_m, both_signs=False, allow_outside_travel=False):
    """One cell: :func:`atlas_cells` of a batch of one (a dict)."""
    return atlas_cells(aircraft_ref, [(de, dr, da)], altitude_m, both_signs, allow_outside_travel)[0]


def batches(keys, workers, largest=8):
    """``keys`` split into batches for ``workers``: about two per worker (each batch builds the
    model once), at most ``largest`` cells each (so the progress bar moves)."""
    size = max(1, min(largest, math.ceil(len(keys) / (2 * workers))))
    return [keys[i:i + size] for i in range(0, len(keys), size)]


@dataclass
class Atlas:
    """Modes per cell of a de x dr grid (degrees only in the dict keys of ``cells``)."""

    de_deg: list
    dr_deg: list
    da_deg: float
    altitude_m: float
    cells: list = field(default_factory=list)  #: row-major over (de, dr)
    aircraft: str = ""

    def cell(self, i, j):
        return self.cells[i * len(self.dr_deg) + j]

    def grids(self):
        """(n_modes, n_stable, stable flat-spin alpha in deg (NaN if none)), arrays (n_de, n_dr)."""
        n = np.zeros((len(self.de_deg), len(self.dr_deg)), int)
        ns = np.zeros_like(n)
        a = np.full(n.shape, np.nan)
        for i in range(n.shape[0]):
            for j in range(n.shape[1]):
                ms = self.cell(i, j)["modes"]
                n[i, j] = len(ms)
                st = [m["alpha_deg"] for m in ms if m["stable"]]
                ns[i, j] = len(st)
                if st:
                    a[i, j] = max(st)
        return n, ns, a

    def to_json(self):
        return {"aircraft": self.aircraft, "de_deg": self.de_deg, "dr_deg": self.dr_deg, "da_deg": self.da_deg,
                "altitude_m": self.altitude_m, "cells": self.cells}


def check_atlas_inputs(aircraft_ref, de_deg, dr_deg, da_deg, altitude_m, workers=1, allow_outside_travel=False,
                       names=("de", "dr", "da", "altitude_m", "workers")):
    """``(de_deg, dr_deg, notes)``: the validated grids and the notes on controls accepted outside
    their travel; raises :class:`~spin_ocp.errors.InputError` naming the first refused value
    (``names`` are the names used in the messages, e.g. the CLI's options)."""
    from .. import validation as check
    from ..aircraft import load_aircraft

    ac = load_aircraft(aircraft_ref)
    grids, notes = [], []
    for key, name, values in (("de", names[0], de_deg), ("dr", names[1], dr_deg), ("da", names[2], [da_deg])):
        values = list(np.atleast_1d(values))
        if not values:
            raise check.InputError(f"{name}: no values given; allowed: one or more deflections in deg")
        for v in values:
            note = check.control(ac, key, v, name, "deg", allow_outside_travel)[1]
            notes += [note] if note else []
        grids.append([float(v) for v in values])
    check.altitude(names[3], altitude_m)
    check.integer(names[4], workers, 1)
    return grids[0], grids[1], notes


def _run_local(controls, workers, args, record, tell=None):
    """Cells on a local process pool whose workers build the model once each and take cells from a
    queue (:func:`atlas_queue_worker`); ``record(key, cell)`` as each cell finishes, ``tell(text)``
    for the workers' compile progress."""
    ref, altitude_m, both_signs, allow, compile = args
    ctx = multiprocessing.get_context("spawn")
    with ctx.Manager() as manager, cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        todo, done = manager.Queue(), manager.Queue()
        for item in controls.items():
            todo.put(item)
        n = min(workers, len(controls))
        for _ in range(n):
            todo.put(None)
        futs = [pool.submit(atlas_queue_worker, ref, todo, done, altitude_m, both_signs, allow, compile)
                for _ in range(n)]
        try:
            for _ in range(len(controls)):
                record(*_next_result(done, futs, tell))
        except BaseException:
            _stop_workers(todo, n)  # the other workers finish their current cell, not the whole queue
            raise
        for f in futs:
            f.result()


def _next_result(done, futs, tell=None, poll_s=0.2):
    """The next ``(key, cell)`` from ``done``, passing the workers' messages on to ``tell``;
    raises a worker's exception as soon as one failed."""
    while True:
        try:
            key, item = done.get(timeout=poll_s)
            if key != MESSAGE:
                return key, item
            if tell:
                tell(item)
        except queue.Empty:
            failed = [f for f in futs if f.done() and f.exception() is not None]
            if failed:
                raise failed[0].exception() from None


def _stop_workers(todo, n):
    """Empty ``todo`` and leave one stop sign per worker."""
    try:
        while True:
            todo.get_nowait()
    except queue.Empty:
        pass
    for _ in range(n):
        todo.put(None)


def _run_batches(controls, executor, scheduler, workers, args, record):
    """Cells in batches (:func:`atlas_cells`) through ``executor`` or a Dask ``scheduler``'s."""
    ref, altitude_m, both_signs, allow, compile = args
    closer = None
    if executor is None:
        executor, closer = make_executor(scheduler, workers)
    try:
        keys = list(controls)
        futs = {executor.submit(atlas_cells, ref, [controls[k] for k in batch], altitude_m, both_signs, allow,
                                compile): batch
                for batch in batches(keys, workers)}
        for fut in cf.as_completed(futs):
            for key, res in zip(futs[fut], fut.result()):
                record(key, res)
    finally:
        if closer:
            closer()


def make_executor(scheduler=None, workers=2):
    """(executor, closer): a Dask executor if ``scheduler`` is an address, else a process pool."""
    if scheduler:
        from dask.distributed import Client

        client = Client(scheduler)
        return client.get_executor(), client.close
    ex = cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
    return ex, ex.shutdown


def spin_atlas(aircraft_ref, de_deg, dr_deg, da_deg=0.0, altitude_m=DEFAULT_ALTITUDE_M, executor=None, workers=2,
               scheduler=None, progress=print, both_signs=False, allow_outside_travel=False, compile=None):
    """Atlas over de x dr (degrees at this edge) at da; cells through ``executor``, a Dask
    ``scheduler``'s, or (neither given) a local pool of ``workers`` processes fed by a queue, each
    building the model once (:func:`atlas_queue_worker`).

    ``aircraft_ref`` is a shipped aircraft name or a folder path (a string: workers load it).
    Every grid value, the altitude and ``workers`` are checked before any worker starts
    (:func:`check_atlas_inputs`). ``progress(message)`` receives one line per finished cell.
    ``compile`` is the mode finder's setting (checked here); when it compiles, the workers load
    the library from the on-disk cache, and on a miss one of them compiles it while the others
    wait (the local pool's compile progress goes to ``progress``, else to standard error).
    """
    from ..compiled import compile_mode

    de_deg, dr_deg, _ = check_atlas_inputs(aircraft_ref, de_deg, dr_deg, da_deg, altitude_m, workers,
                                           allow_outside_travel)
    compile_mode(compile)
    own = executor is None and not scheduler
    controls = {(i, j): (deg2rad(de_deg[i]), deg2rad(dr_deg[j]), deg2rad(float(da_deg)))
                for i in range(len(de_deg)) for j in range(len(dr_deg))}
    bar = progress_bar(total=len(controls), desc="atlas cells", unit="cell")
    done = {}

    def record(key, res):
        done[key] = res
        bar.update(1)
        if progress:
            st = sum(m["stable"] for m in res["modes"])
            bar.echo(progress, f"[{len(done)}/{len(controls)}] de {res['de_deg']:+.1f} dr {res['dr_deg']:+.1f} deg: "
                     f"{len(res['modes'])} mode(s), {st} stable ({res['wall_time_s']:.1f} s)")

    def tell(text):
        if progress:
            bar.echo(progress, text)
        else:
            print(text, file=sys.stderr)

    args = (str(aircraft_ref), float(altitude_m), both_signs, allow_outside_travel, compile)
    try:
        if own:
            _run_local(controls, workers, args, record, tell)
        else:
            _run_batches(controls, executor, scheduler, workers, args, record)
    finally:
        bar.close()
    return Atlas(de_deg, dr_deg, float(da_deg), float(altitude_m), [done[k] for k in controls], str(aircraft_ref))
