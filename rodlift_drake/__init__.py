"""rodlift: aerial transport of a rod-like object (Pereira & Dimarogonas).

Layers: ``model`` (the mathematics, CasADi, written once) -> ``systems``
(Drake LeafSystems and Diagram builders) -> ``analysis`` (linearization,
stability); the FMU export lives in the top-level ``fmu/`` folder.
"""

from rodlift_drake.params import Params, paper

__all__ = ["Params", "paper"]
