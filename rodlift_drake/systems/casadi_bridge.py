"""Evaluate a CasADi ``Function`` of the model on Drake scalars (float or AutoDiffXd).

The inputs at positions ``varying`` come with each call; the others (parameters,
gains) are ``fixed`` at construction. For float the function runs through a bound
buffer (compiled to native code when it is large, ``rodlift_drake.model.native``)
with the fixed inputs written once; for AutoDiffXd the values come from the
function and the gradients from its exact Jacobians (chain rule with the inputs'
gradients), so Drake's ``Linearize`` sees the model's exact derivatives.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import casadi as ca
import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from rodlift_drake.model.native import NumericFunction


class CasadiEvaluator:
    """``function`` with the inputs ``fixed`` ({index: value}); a call passes the
    ``varying`` inputs in order and returns every output as a flat array (of
    ``scalar``: float, or AutoDiffXd)."""

    def __init__(
        self,
        function: ca.Function,
        varying: Sequence[int],
        fixed: Mapping[int, object] | None = None,
        scalar: type = float,
    ):
        self.function = function
        self.varying = tuple(varying)
        self.fixed = {i: np.asarray(v, dtype=float).reshape(-1) for i, v in (fixed or {}).items()}
        missing = set(range(function.n_in())) - set(self.varying) - set(self.fixed)
        if missing:
            raise ValueError(
                f"{function.name()}: inputs {sorted(missing)} neither varying nor fixed"
            )
        self.autodiff = scalar is not float
        if self.autodiff:
            self._jacobian = self._jacobian_function()
            self.call = lambda *args: self._autodiff_call(args)
        else:  # the hot path: a bound buffer, outputs as views valid until the next call
            self.call = NumericFunction(function, constants=self.fixed, views=True).fast

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        return self.call(*args)

    def _jacobian_function(self) -> ca.Function:
        fn = self.function
        sym_in = fn.sx_in()
        sym_out = fn.call(sym_in)
        jacs = [ca.jacobian(o, sym_in[i]) for o in sym_out for i in self.varying]
        return ca.Function(fn.name() + "_jac", sym_in, jacs)

    def _autodiff_call(self, args: Sequence[np.ndarray]) -> list[np.ndarray]:
        plain: list[np.ndarray] = [None] * self.function.n_in()  # type: ignore[list-item]
        grads = {}
        for i, value in self.fixed.items():
            plain[i] = value
        for i, a in zip(self.varying, args, strict=True):
            a = np.asarray(a)
            if a.dtype == object:
                plain[i] = ExtractValue(a).reshape(-1)
                grads[i] = ExtractGradient(a)
            else:
                plain[i] = np.asarray(a, dtype=float).reshape(-1)
        nderiv = max((g.shape[1] for g in grads.values()), default=0)
        values = self.function.call(plain)
        jacs = self._jacobian.call(plain)
        out, k = [], 0
        for value in values:
            value = np.asarray(value).reshape(-1)
            grad = np.zeros((value.size, nderiv))
            for i in self.varying:
                g = grads.get(i)
                if g is not None and g.shape[1] == nderiv and nderiv:
                    grad += np.asarray(jacs[k]) @ g
                k += 1
            out.append(InitializeAutoDiff(value, grad).reshape(-1))
        return out
