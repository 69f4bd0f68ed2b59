"""The spin model as a Functional Mock-up Unit (FMI 2.0 or 3.0, model exchange and co-simulation).

``build_fmu(aircraft, out_dir)`` writes ``<aircraft>.fmu``: CasADi-generated C of the dynamics
and outputs, spin_ocp's FMI wrapper (``fmi2_wrapper.c`` / ``fmi3_wrapper.c`` on the shared
``spin_fmu_core.h``), ``modelDescription.xml`` (13 states,
4 inputs with the aircraft's limits as min/max, 30 outputs with FMI units, initial-state
parameters), the binary for this platform and ``sources/`` to rebuild it elsewhere, with the
data's provenance (and NASA's notice for an imported GTM) in the description and documentation.
"""

from .build import DEFAULT_STEP_S, build_fmu, model_identifier
from .provenance import FmuError, read_provenance

__all__ = ["build_fmu", "model_identifier", "read_provenance", "FmuError", "DEFAULT_STEP_S"]
