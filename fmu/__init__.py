"""rodlift_fmu: the controller and the plant as native FMI 2.0 FMUs (generated C of
``rodlift_drake.model`` plus a hand-written FMI wrapper in ``c/``).

- ``export_fmu(scenario, out, component="controller"|"plant")``: one ``.fmu`` with
  Model Exchange and Co-Simulation, a binary for this platform and ``sources/``;
- ``export_ssp(scenario, out)``: both FMUs connected in a closed loop (SSP 1.0);
- ``rodlift_fmu.cosim``: run the loop in fmpy, OSP libcosim or ecos.

Variable names and layouts: ``rodlift_fmu.variables``.
"""

from rodlift_fmu.build import BuildError, export_fmu
from rodlift_fmu.ssp import export_ssp

__all__ = ["BuildError", "export_fmu", "export_ssp"]
