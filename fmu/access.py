"""One FMU instance through fmpy, FMI 2.0 and 3.0 alike.

Variables are addressed by their FMI 3.0 names: the arrays ``x`` (36), ``u``, ``jet``,
``position_error``, ``T``, ``z`` (20) and ``der(z)``, and the scalars by name (``V``,
``m``, ``gains.position.kp`` ...). For an FMI 2.0 FMU the same names stand for the runs
of scalars ``x.p_x .. x.Omega_z`` etc. (grouped by ``rodlift_fmu.variables.fmi3_name``),
so code written against this class (the masters of ``rodlift_fmu.cosim``,
``rodlift_fmu.linearize``) runs either version unchanged.

Example::

    with FmuInstance("plant.fmu", kind="me") as plant:
        plant.start()
        A = plant.jacobian(["der(z)"], ["z"])   # 20 x 20, exact (directional derivatives)
"""

from __future__ import annotations

import ctypes
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rodlift_drake.errors import InvalidInput
from rodlift_fmu.variables import fmi3_name


@dataclass
class Port:
    """An FMI 3.0 variable, or the run of FMI 2.0 scalars standing for it."""

    name: str
    vrs: list[int]  # FMI 2.0: one per element; FMI 3.0: one
    size: int
    type: str  # Real (Float64) or Boolean
    causality: str
    start: list[float] = field(default_factory=list)


def _floats(text: Any) -> list[float]:
    if text is None:
        return []
    if isinstance(text, (int, float)):
        return [float(text)]
    return [
        float(v) if v not in ("true", "false") else float(v == "true") for v in str(text).split()
    ]


def read_ports(md: Any) -> dict[str, Port]:
    """The ports of a model description read by fmpy (either FMI version): FMI 3.0
    arrays as they are, scalars grouped as ``fmi3_name`` says (FMI 2.0, and FMI 3.0
    FMUs exported without arrays)."""
    ports: dict[str, Port] = {}
    three = md.fmiVersion.startswith("3")
    for v in md.modelVariables:
        typ = "Boolean" if v.type == "Boolean" else "Real"
        if three and v.dimensions:
            size = int(np.prod([int(d.start) for d in v.dimensions]))
            ports[v.name] = Port(
                v.name, [v.valueReference], size, typ, v.causality, _floats(v.start)
            )
            continue
        name = fmi3_name(v.name)
        port = ports.get(name)
        if port is None or port.type != typ:
            ports[name] = Port(name, [], 0, typ, v.causality)
            port = ports[name]
        port.vrs.append(v.valueReference)
        port.size += 1
        port.start += _floats(v.start)
    return ports


class FmuInstance:
    """One instance (``kind`` "cs" or "me") of ``path``, version-neutral."""

    def __init__(
        self,
        path: str | Path,
        kind: str = "cs",
        name: str = "rodlift",
        *,
        unzip_dir: str | Path | None = None,
        logger: Any = None,
    ):
        from fmpy import extract, read_model_description

        if kind not in ("cs", "me"):
            raise InvalidInput(f"kind must be 'cs' or 'me', got {kind!r}")
        self.path = Path(path)
        self.md = read_model_description(str(self.path))
        self.version = 3 if self.md.fmiVersion.startswith("3") else 2
        self.kind = kind
        self.ports = read_ports(self.md)
        self._own_dir = unzip_dir is None
        self.dir = (
            extract(str(self.path), unzipdir=tempfile.mkdtemp(prefix="rodlift_fmu_"))
            if unzip_dir is None
            else str(unzip_dir)
        )
        iface = self.md.coSimulation if kind == "cs" else self.md.modelExchange
        if iface is None:
            raise InvalidInput(f"{self.path} has no {'Co-Simulation' if kind == 'cs' else 'ME'}")
        args = {
            "guid": self.md.guid,
            "unzipDirectory": self.dir,
            "modelIdentifier": iface.modelIdentifier,
            "instanceName": name,
        }
        if self.version == 3:
            from fmpy.fmi3 import FMU3Model, FMU3Slave

            self.fmu = (FMU3Slave if kind == "cs" else FMU3Model)(**args)
            if logger is not None:
                self.fmu.instantiate(logMessage=logger.log_message)
            else:
                self.fmu.instantiate()
        else:
            from fmpy.fmi2 import FMU2Model, FMU2Slave

            self.fmu = (FMU2Slave if kind == "cs" else FMU2Model)(**args)
            self.fmu.instantiate(callbacks=None if logger is None else logger.callbacks)
        self.n_states = self.md.numberOfContinuousStates if self.version == 2 else 0
        if self.version == 3:
            self.n_states = sum(
                self.ports[fmi3_name(d.variable.name)].size for d in self.md.derivatives
            )
        self.time = 0.0

    # --- life cycle
    def start(self, start_time: float = 0.0, stop_time: float | None = None) -> FmuInstance:
        """Initialization with the start values; ME ends in continuous-time mode."""
        if self.version == 3:
            self.fmu.enterInitializationMode(startTime=start_time, stopTime=stop_time)
            self.fmu.exitInitializationMode()
            if self.kind == "me":
                self.fmu.updateDiscreteStates()
                self.fmu.enterContinuousTimeMode()
        else:
            self.fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
            self.fmu.enterInitializationMode()
            self.fmu.exitInitializationMode()
            if self.kind == "me":
                self.fmu.enterContinuousTimeMode()
        self.time = start_time
        return self

    def close(self) -> None:
        try:
            self.fmu.freeInstance()
        finally:
            if self._own_dir:
                shutil.rmtree(self.dir, ignore_errors=True)

    def __enter__(self) -> FmuInstance:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # --- values
    def port(self, name: str) -> Port:
        try:
            return self.ports[name]
        except KeyError:
            raise InvalidInput(f"{self.path.name} has no variable {name!r}") from None

    def get(self, name: str) -> np.ndarray:
        p = self.port(name)
        if p.type == "Boolean":
            if self.version == 3:
                return np.array(self.fmu.getBoolean(p.vrs, p.size), dtype=bool)
            return np.array(self.fmu.getBoolean(p.vrs), dtype=bool)
        if self.version == 3:
            return np.array(self.fmu.getFloat64(p.vrs, p.size))
        return np.array(self.fmu.getReal(p.vrs))

    def set(self, name: str, values: Any) -> None:
        p = self.port(name)
        vals = np.atleast_1d(np.asarray(values)).reshape(-1)
        if vals.size != p.size:
            raise InvalidInput(f"{name}: {vals.size} values for {p.size} elements")
        if p.type == "Boolean":
            self.fmu.setBoolean(p.vrs, [bool(v) for v in vals])
        elif self.version == 3:
            self.fmu.setFloat64(p.vrs, [float(v) for v in vals])
        else:
            self.fmu.setReal(p.vrs, [float(v) for v in vals])

    def do_step(self, t: float, h: float) -> None:
        self.fmu.doStep(t, h)
        self.time = t + h

    def set_time(self, t: float) -> None:
        self.fmu.setTime(t)
        self.time = t

    # --- Model Exchange states
    def states(self) -> np.ndarray:
        z = (ctypes.c_double * self.n_states)()
        self.fmu.getContinuousStates(z, self.n_states)
        return np.array(z)

    def set_states(self, z: np.ndarray) -> None:
        arr = (ctypes.c_double * self.n_states)(*[float(v) for v in z])
        self.fmu.setContinuousStates(arr, self.n_states)

    def derivatives(self) -> np.ndarray:
        dz = (ctypes.c_double * self.n_states)()
        if self.version == 3:
            self.fmu.getContinuousStateDerivatives(dz, self.n_states)
        else:
            self.fmu.getDerivatives(dz, self.n_states)
        return np.array(dz)

    # --- derivatives
    def _vrs(self, names: list[str]) -> tuple[list[int], int]:
        ports = [self.port(n) for n in names]
        return [vr for p in ports for vr in p.vrs], sum(p.size for p in ports)

    def directional(self, unknowns: list[str], knowns: list[str], seed: Any) -> np.ndarray:
        """d unknowns = J seed (the FMU's GetDirectionalDerivative)."""
        unk, n_unk = self._vrs(unknowns)
        kn, n_kn = self._vrs(knowns)
        seed = [float(v) for v in np.asarray(seed, dtype=float).reshape(-1)]
        if len(seed) != n_kn:
            raise InvalidInput(f"seed has {len(seed)} entries for {n_kn} known elements")
        if self.version == 3:
            return np.array(self.fmu.getDirectionalDerivative(unk, kn, seed, n_unk))
        return np.array(self.fmu.getDirectionalDerivative(unk, kn, seed))

    def adjoint(self, unknowns: list[str], knowns: list[str], seed: Any) -> np.ndarray:
        """J^T seed (FMI 3.0 GetAdjointDerivative; seed over the unknowns)."""
        if self.version != 3:
            raise InvalidInput("adjoint derivatives are an FMI 3.0 function")
        unk, n_unk = self._vrs(unknowns)
        kn, n_kn = self._vrs(knowns)
        seed = [float(v) for v in np.asarray(seed, dtype=float).reshape(-1)]
        if len(seed) != n_unk:
            raise InvalidInput(f"seed has {len(seed)} entries for {n_unk} unknown elements")
        return np.array(self.fmu.getAdjointDerivative(unk, kn, seed, n_kn))

    def jacobian(self, unknowns: list[str], knowns: list[str]) -> np.ndarray:
        """The Jacobian d unknowns / d knowns, one directional derivative per column."""
        _, n_kn = self._vrs(knowns)
        cols = [self.directional(unknowns, knowns, e) for e in np.eye(n_kn)]
        _, n_unk = self._vrs(unknowns)
        return np.array(cols).T.reshape(n_unk, n_kn)
