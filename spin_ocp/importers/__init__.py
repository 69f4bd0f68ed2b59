"""Importers of third-party aerodynamic data bases into spin_ocp aircraft folders.

- :func:`import_gtm`: NASA's Generic Transport Model (AirSTAR T2) polynomial aero data base
  (NASA Open Source Agreement 1.3; converted output stays outside the spin_ocp repository).
"""

from .gtm import GtmChecksumWarning, import_gtm, read_gtm_mat

__all__ = ["import_gtm", "read_gtm_mat", "GtmChecksumWarning"]
