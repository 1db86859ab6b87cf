"""Evaluate a CasADi ``Function`` of the model on Drake scalars (float or AutoDiffXd).

For AutoDiffXd the values come from the function and the gradients from its
exact Jacobians (chain rule with the inputs' gradients), so Drake's
``Linearize`` sees the model's exact derivatives.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff

from rodlift_drake.model.native import NumericFunction


class CasadiEvaluator:
    """Calls ``function`` with Drake-scalar arrays for the inputs listed in
    ``varying`` and fixed float arrays for the others (e.g. parameters)."""

    def __init__(self, function: ca.Function, varying: Sequence[int]):
        self.function = function
        self.varying = tuple(varying)
        self._jacobian: ca.Function | None = None
        self._numeric = NumericFunction(function)

    def _jacobian_function(self) -> ca.Function:
        if self._jacobian is None:
            fn = self.function
            sym_in = fn.sx_in()
            sym_out = fn.call(sym_in)
            jacs = [ca.jacobian(o, sym_in[i]) for o in sym_out for i in self.varying]
            self._jacobian = ca.Function(fn.name() + "_jac", sym_in, jacs)
        return self._jacobian

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        is_autodiff = any(
            isinstance(a, np.ndarray)
            and a.dtype == object
            and a.size
            and isinstance(a.flat[0], AutoDiffXd)
            for a in (args[i] for i in self.varying)
        )
        if not is_autodiff:
            return self._numeric(*args)
        plain = []
        grads = {}
        for i, a in enumerate(args):
            if i in self.varying and isinstance(a, np.ndarray) and a.dtype == object:
                plain.append(ExtractValue(a).reshape(-1))
                grads[i] = ExtractGradient(a)
            else:
                plain.append(np.asarray(a, dtype=float).reshape(-1))
        nderiv = max((g.shape[1] for g in grads.values()), default=0)
        values = self.function.call(plain)
        jacs = self._jacobian_function().call(plain)
        out = []
        k = 0
        for value in values:
            value = np.asarray(value).reshape(-1)
            grad = np.zeros((value.size, nderiv))
            for i in self.varying:
                jac = np.asarray(jacs[k])
                k += 1
                g = grads.get(i)
                if g is not None and g.shape[1] == nderiv and nderiv:
                    grad += jac @ g
            out.append(InitializeAutoDiff(value, grad).reshape(-1))
        return out
