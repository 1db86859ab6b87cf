"""Fast numeric evaluation of the model's CasADi functions.

``NumericFunction`` binds a CasADi ``FunctionBuffer`` to preallocated arrays: a call
costs about 0.5 us of overhead instead of about 25 us for ``Function.call``.
Large functions (the problem-2 controller has ~35k instructions) are also compiled
to native code once per machine (CasADi-generated C, ``gcc -O0``: ~1.5 s, then
~4x faster than CasADi's virtual machine), cached under ``$RODLIFT_CACHE`` (default
``~/.cache/rodlift``) by a hash of the generated source. Set ``RODLIFT_NATIVE=0``
to use the virtual machine only; any compiler failure falls back to it.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

#: Functions with fewer instructions run fast enough in CasADi's virtual machine.
NATIVE_MIN_INSTRUCTIONS = 3000
COMPILE_FLAGS = ("-O0", "-shared", "-fPIC")


def _cache_dir() -> Path:
    return Path(os.environ.get("RODLIFT_CACHE", Path.home() / ".cache" / "rodlift"))


def compiled(fn: ca.Function) -> ca.Function:
    """``fn`` as a native external function when worthwhile and possible, else ``fn``."""
    if (
        os.environ.get("RODLIFT_NATIVE", "1") == "0"
        or fn.n_instructions() < NATIVE_MIN_INSTRUCTIONS
    ):
        return fn
    compiler = shutil.which(os.environ.get("CC", "gcc"))
    if compiler is None:
        return fn
    gen = ca.CodeGenerator(f"{fn.name()}.c")
    gen.add(fn)
    source = gen.dump()
    digest = hashlib.sha256((source + " ".join(COMPILE_FLAGS)).encode()).hexdigest()[:20]
    library = _cache_dir() / f"{fn.name()}_{digest}.so"
    try:
        if not library.exists():
            library.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=library.parent) as tmp:
                c_file = Path(tmp) / f"{fn.name()}.c"
                c_file.write_text(source)
                out = Path(tmp) / library.name
                subprocess.run(
                    [compiler, *COMPILE_FLAGS, "-o", str(out), str(c_file), "-lm"],
                    check=True,
                    capture_output=True,
                )
                os.replace(out, library)
        return ca.external(fn.name(), str(library))
    except (OSError, subprocess.CalledProcessError, RuntimeError) as exc:
        warnings.warn(
            f"native compilation of {fn.name()} failed ({exc}); using CasADi's VM", stacklevel=2
        )
        return fn


class NumericFunction:
    """Numeric (float) evaluation of a CasADi function through a bound buffer."""

    def __init__(self, fn: ca.Function, native: bool = True):
        self.function = fn
        if not all(fn.sparsity_out(i).is_dense() for i in range(fn.n_out())):
            # buffers hold the nonzeros only: densify structurally sparse outputs
            sym = fn.sx_in()
            fn = ca.Function(
                fn.name(), sym, [ca.densify(o) for o in fn.call(sym)], fn.name_in(), fn.name_out()
            )
        impl = compiled(fn) if native else fn
        self._args = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self._res = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        self._impl = impl  # keeps the buffer's function alive
        self._buffer, self._eval = impl.buffer()
        for i, arr in enumerate(self._args):
            self._buffer.set_arg(i, memoryview(arr))
        for i, arr in enumerate(self._res):
            self._buffer.set_res(i, memoryview(arr))

    def __call__(self, *args) -> list[np.ndarray]:
        for dst, src in zip(self._args, args, strict=True):
            dst[:] = np.asarray(src, dtype=float).reshape(-1)
        self._eval()
        return [r.copy() for r in self._res]
