"""Exact time derivatives along a (partially) closed-loop flow.

The backstepping laws need u', u'' of virtual controls along the closed loop
(docs: theory/control). With the state y, its rate expressions, and reference jets whose
time derivative is the shift p^(k) -> p^(k+1), ``Flow.d`` is the Lie derivative
d/dt expr = d expr/dy y' + sum_k d expr/dp^(k) p^(k+1), computed symbolically
(forward mode), never by finite differences.
"""

from __future__ import annotations

import casadi as ca


class Jet:
    """Symbols p^(0), ..., p^(order) of one 3-vector reference, stacked."""

    def __init__(self, name: str, order: int):
        self.name = name
        self.order = order
        self.sym = ca.SX.sym(name, 3 * (order + 1))

    def __getitem__(self, k: int) -> ca.SX:
        if not 0 <= k <= self.order:
            raise IndexError(f"jet {self.name} has orders 0..{self.order}, asked {k}")
        return self.sym[3 * k : 3 * k + 3]


class Flow:
    """A vector field on (state, jets) along which expressions are differentiated.

    Every state block is registered with its rate, or with ``None`` while the
    rate is not known yet (a law that would need it raises instead of silently
    treating it as constant)."""

    def __init__(self, jets: list[Jet], blocks: dict[str, ca.SX]):
        self.jets = list(jets)
        self.blocks = dict(blocks)
        self.rates: dict[str, ca.SX | None] = dict.fromkeys(blocks)

    def with_rates(self, **rates: ca.SX) -> Flow:
        """A new flow that also knows block' = rate for the given blocks."""
        out = Flow(self.jets, self.blocks)
        out.rates = {**self.rates, **rates}
        return out

    def d(self, expr: ca.SX) -> ca.SX:
        """Exact d/dt of ``expr`` along the flow."""
        total = ca.SX.zeros(expr.shape)
        for name, sym in self.blocks.items():
            rate = self.rates[name]
            if rate is None:
                if ca.depends_on(expr, sym):
                    raise ValueError(f"d/dt needs the rate of {name}, not known at this stage")
                continue
            total += ca.jtimes(expr, sym, rate)
        for jet in self.jets:
            top = jet.sym[3 * jet.order :]
            if ca.depends_on(expr, top):
                raise ValueError(f"d/dt needs the reference {jet.name} beyond order {jet.order}")
            total += ca.jtimes(expr, jet.sym[: 3 * jet.order], jet.sym[3:])
        return total
