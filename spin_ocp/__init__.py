"""spin_ocp: flight dynamics of aircraft spinning, built on CasADi.

Nothing here builds CasADi objects at import time; models are built when asked for.
"""

__version__ = "0.1.0"


def load_aircraft(name_or_path):
    """Load an aircraft by name (a folder under ``tables/``) or by path to its folder."""
    from .aircraft import load_aircraft as _load

    return _load(name_or_path)


__all__ = ["load_aircraft", "__version__"]
