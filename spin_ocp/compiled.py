"""NLP solvers and Functions from generated, compiled and cached C (CasADi's virtual machine as fallback).

:func:`make_nlpsol` is the one entry point for every Ipopt problem of spin_ocp::

    solver = make_nlpsol("spin_trim", {"x": z, "p": p, "f": f, "g": g}, opts, compile="auto")

It builds the nlpsol on the virtual machine (VM), generates the C code of the functions Ipopt
calls (objective, constraints, gradient, Jacobian, Hessian of the Lagrangian), and loads them
from a shared library in the on-disk cache (:mod:`spin_ocp.compile_cache`), compiling it first
when the cache has no valid entry. The returned Function is called exactly like the VM one and
gives the same optimum. :func:`build_nlpsol` returns the same solver with a record of what
happened (compiled or not, cache hit, compile time, message).

``compile``:

* ``"auto"`` (default) -- where compiling pays for itself (``auto_compiles=True``, the recovery
  OCP: seconds of Hessian evaluations per solve), compile when a C compiler is found, otherwise
  the VM runs with one message saying so; where it does not (``auto_compiles=False``, the small
  trim NLPs: a compile of the tables' Hessians costs tens of seconds and saves milliseconds per
  solve), the VM runs;
* ``True`` -- compile; :class:`~spin_ocp.compile_cache.CompileError` if there is no compiler;
* ``False`` -- the VM (``--no-compile`` on the command line, ``compile = false`` in a problem file).

The default can be set per process by the environment variable ``SPIN_OCP_COMPILE``
(``auto``, ``1``/``yes``, ``0``/``no``); an explicit argument wins over it. ``flags`` (default
``$SPIN_OCP_CFLAGS`` or ``-O1``; the spin trim's library ``-O3``, :data:`spin_ocp.spin.trim.TRIM_CFLAGS`)
are the optimisation flags of the code; the tables compile at -O0.

Compiling prints progress (the C size, the compiler, a heartbeat every 15 s, the compile time)
through ``say``; the solve starts once the library is loaded. Only the first run of a given
problem structure pays for it: the library is found by the content hash of its C text, so a new
altitude or new bounds reuse it, while new tables or a new N compile again.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass

import casadi as ca

from . import compile_cache as cc
from .c_runtime import VERSION as RUNTIME_VERSION
from .c_runtime import (with_hot_helpers, with_inline_moves, with_loop_contraction, with_register_products,
                        with_shaped_products, with_table_memo)
from .errors import SpinOcpError

ENV_COMPILE = "SPIN_OCP_COMPILE"
C_NAME = "spin_ocp_nlp"  #: name inside the generated C (fixed, so the hash depends on content only)
NO_COMPILER = ("no C compiler found ({cc}): {name} runs on CasADi's virtual machine (same results, slower). "
               "Install gcc or set CC to compile it; pass --no-compile (or compile = false) to choose the "
               "virtual machine and silence this message")


def _stderr(msg):
    print(msg, file=sys.stderr)


@dataclass(frozen=True)
class Build:
    """What :func:`build_nlpsol` / :func:`build_function` did."""

    solver: ca.Function  #: the nlpsol (or external Function) to call
    compiled: bool  #: True if it runs compiled C
    cache_hit: bool  #: True if the library came from the cache (no compile in this call)
    key: str  #: content hash of the entry ('' on the VM)
    library: str  #: path of the shared library ('' on the VM)
    compile_time_s: float  #: time spent compiling in this call (0 on a hit or on the VM)
    codegen_time_s: float  #: time spent hashing the graph and (on a miss) generating the C text
    message: str  #: why the VM runs, or '' when compiled
    functions: dict = None  #: name -> Function of the ``extra`` functions (compiled externals or the originals)


def compile_mode(value=None, where="compile") -> str | bool:
    """Normalise a compile setting to "auto", True or False (None: $SPIN_OCP_COMPILE or "auto")."""
    if value is None:
        value = os.environ.get(ENV_COMPILE, "auto")
    if isinstance(value, bool):
        return value
    v = str(value).strip().lower()
    if v == "auto":
        return "auto"
    if v in ("1", "yes", "true", "on"):
        return True
    if v in ("0", "no", "false", "off"):
        return False
    raise SpinOcpError(f"{where}: compile must be \"auto\", true or false, got {value!r}")


def _no_compiler_text(name):
    ccv = os.environ.get("CC")
    where = f"CC={ccv!r} does not run" if ccv else "CC unset; gcc and cc not on PATH"
    return NO_COMPILER.format(cc=where, name=name)


def generated_c(functions) -> str:
    """The C text of ``functions`` (one file, CasADi's CodeGenerator, fixed internal name), its
    B-spline contraction in loop form, its dense products with the sums in registers, its constant
    tables remembered per thread and its hot runtime helpers at -O3 (:mod:`spin_ocp.c_runtime`: the
    same arithmetic)."""
    gen = ca.CodeGenerator(C_NAME, {})
    for f in functions:
        gen.add(f)
    text = with_loop_contraction(gen.dump())[0]
    text = with_shaped_products(with_register_products(text)[0])[0]
    text = with_inline_moves(with_table_memo(text)[0])[0]
    return with_hot_helpers(text)


def nlp_functions(vm_solver) -> list:
    """The functions a compiled nlpsol loads: the NLP oracle and every derivative Ipopt calls."""
    return [vm_solver.oracle()] + [vm_solver.get_function(n) for n in vm_solver.get_function()]


def content_of(functions, names=()) -> str:
    """What the generated C is a function of: the expression graphs serialized in one stream
    (every table constant included, once: shared subgraphs are written once per stream, not
    once per Function) and the names of the derived functions generated with them (which
    follow from the solver's options, e.g. no Hessian with a limited-memory one). Options that
    do not change the code (tolerances, print levels, callbacks) are not part of it."""
    stream = ca.StringSerializer()
    stream.pack(list(functions))
    return " ".join(names) + "\n" + stream.encode()


class _Lazy:
    """The Functions to generate (called on a cache miss) and the graph that keys the cache."""

    def __init__(self, graph, make, names=()):
        self.graph, self._make, self.names = graph, make, tuple(names)

    def __call__(self):
        return self._make()


def _library(name, functions, mode, flags, say):
    """(library path or None, Build fields) for ``functions``; None means: run on the VM.

    ``functions`` is a callable returning the list (it is only called on a cache miss, where
    the C is generated); ``functions.graph`` the Functions whose serialization keys the cache."""
    compiler = cc.find_compiler()
    if compiler is None:
        if mode is True:
            raise cc.CompileError(_no_compiler_text(name).split(":")[0] + f": cannot compile {name}; "
                                  "install gcc, set CC, or pass --no-compile")
        msg = _no_compiler_text(name)
        say(msg)
        return None, dict(cache_hit=False, key="", compile_time_s=0.0, codegen_time_s=0.0, message=msg)
    t0 = time.perf_counter()
    key = cc.entry_key(content_of(functions.graph, functions.names) + "\n" + RUNTIME_VERSION, compiler, flags)
    t_gen = time.perf_counter() - t0
    lib = cc.lookup(key, say)
    hit, t_comp = lib is not None, 0.0
    if not hit:
        with cc.build_lock(key, name, say):  # another process may be compiling the same entry
            lib = cc.lookup(key, say)
            hit = lib is not None
            if not hit:
                t1 = time.perf_counter()
                text = generated_c(functions())
                t_gen += time.perf_counter() - t1
                t1 = time.perf_counter()
                lib = cc.build(key, text, compiler, name, flags, say, codegen_s=t_gen)
                t_comp = time.perf_counter() - t1
    return lib, dict(cache_hit=hit, key=key, compile_time_s=t_comp, codegen_time_s=t_gen, message="")


def build_nlpsol(name, nlp, opts=None, compile=None, say=_stderr, flags=None,
                 auto_compiles=True, extra=()) -> Build:
    """An Ipopt nlpsol of ``nlp`` (dict x, p, f, g of CasADi expressions) with options ``opts``,
    compiled from cached C when ``compile`` allows; see the module notes. Returns a :class:`Build`.

    ``extra``: Functions the caller evaluates itself next to the solver (e.g. a residual and its
    Jacobian for Newton steps); they go into the same library (one compile) and come back in
    ``Build.functions`` by name, compiled or as given."""
    opts = dict(opts or {})
    extra = list(extra)
    mode = compile_mode(compile, f"nlpsol {name}")
    vm = ca.nlpsol(name, "ipopt", nlp, opts)
    same = {f.name(): f for f in extra}
    if mode is False or (mode == "auto" and not auto_compiles):
        why = "virtual machine requested" if mode is False else "virtual machine (compiling does not pay here)"
        return Build(vm, False, False, "", "", 0.0, 0.0, why, same)
    lazy = _Lazy([vm.oracle()] + extra, lambda: nlp_functions(vm) + extra,
                 ["nlpsol ipopt"] + list(vm.get_function()) + [f.name() for f in extra])
    lib, info = _library(name, lazy, mode, flags, say)
    if lib is None:
        return Build(vm, False, library="", functions=same, **info)
    solver = ca.nlpsol(name, "ipopt", str(lib), opts)
    ext = {f.name(): ca.external(f.name(), str(lib)) for f in extra}
    return Build(solver, True, library=str(lib), functions=ext, **info)


def make_nlpsol(name, nlp, opts=None, compile=None, say=_stderr, flags=None,
                auto_compiles=True) -> ca.Function:
    """The solver of :func:`build_nlpsol` alone (a CasADi nlpsol Function)."""
    return build_nlpsol(name, nlp, opts, compile, say, flags, auto_compiles).solver


def build_function(fun: ca.Function, compile=None, say=_stderr, flags=None) -> Build:
    """``fun`` as compiled C loaded through ``casadi.external`` (same name, inputs, outputs),
    from the cache when present; ``fun`` itself when the VM runs. Returns a :class:`Build`."""
    mode = compile_mode(compile, f"function {fun.name()}")
    if mode is False:
        return Build(fun, False, False, "", "", 0.0, 0.0, "virtual machine requested")
    lib, info = _library(fun.name(), _Lazy([fun], lambda: [fun]), mode, flags, say)
    if lib is None:
        return Build(fun, False, library="", **info)
    return Build(ca.external(fun.name(), str(lib)), True, library=str(lib), **info)
