"""spin_ocp: flight dynamics of aircraft spinning, built on CasADi.

The public API is flat and lazy: ``import spin_ocp as so`` imports no CasADi and builds nothing;
each name below is imported from its module on first use::

    ac = so.load_aircraft("wamira_like")
    model = so.SpinModel(ac)
    trim = so.rectilinear_trim(model, V=46.3, altitude=3048.0)
    modes = so.find_spin_modes(model, [-0.436, -0.436, 0.0], 3048.0)
"""

import sys
import types

__version__ = "0.1.0"

#: public name -> (module, attribute), imported on first access
_API = {
    "load_aircraft": ("aircraft", "load_aircraft"),
    "SpinModel": ("dynamics", "SpinModel"),
    "rectilinear_trim": ("trim", "rectilinear_trim"),
    "simulate": ("simulate", "simulate"),
    "ControlSchedule": ("simulate", "ControlSchedule"),
    "load_manoeuvre": ("manoeuvre", "load_manoeuvre"),
    "run_manoeuvre": ("manoeuvre", "run_manoeuvre"),
    "find_spin_modes": ("spin.modes", "find_spin_modes"),
    "continue_spin": ("spin.continuation", "continue_spin"),
    "load_recovery_problem": ("recovery.problem", "load_recovery_problem"),
    "solve_recovery": ("recovery.solve", "solve_recovery"),
    "generate_c": ("codegen", "generate_c"),
    "build_fmu": ("fmu.build", "build_fmu"),
    "SpinOcpError": ("errors", "SpinOcpError"),
    "InputError": ("errors", "InputError"),
}


class _FlatPackage(types.ModuleType):
    """The package module: importing a submodule that shares a public name (``spin_ocp.simulate``)
    binds it in ``sys.modules`` only, so ``spin_ocp.simulate`` stays the function."""

    def __setattr__(self, name, value):
        if name in _API and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _FlatPackage


def __getattr__(name):
    if name in _API:
        import importlib

        module, attr = _API[name]
        value = getattr(importlib.import_module(f"{__name__}.{module}"), attr)
        globals()[name] = value  # later look-ups skip this function
        return value
    raise AttributeError(f"module 'spin_ocp' has no attribute '{name}'")


def __dir__():
    return sorted(list(globals()) + list(_API))


__all__ = sorted(_API) + ["__version__"]
