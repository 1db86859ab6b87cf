"""Fast numeric evaluation of the model's CasADi functions.

``NumericFunction`` binds a CasADi ``FunctionBuffer`` to preallocated arrays: a call
costs about 0.5 us of overhead instead of about 25 us for ``Function.call``.
Large functions (the problem-2 controller has ~35k instructions) are also compiled
to native code once per machine (CasADi-generated C, ``gcc -O0``: ~1.5 s, then
~4x faster than CasADi's virtual machine; higher levels take minutes on code this
size for a few tens of percent), cached under ``$RODLIFT_CACHE`` (default
``~/.cache/rodlift``) by a hash of the generated source, the CasADi version and the
compiler command, so a changed model or tool gets a new library. Two processes
that need the same library at once compile it once: the second waits on a file
lock and loads the first one's result. Set ``RODLIFT_NATIVE=0`` to use the
virtual machine only; any compiler failure falls back to it with a warning.
"""

from __future__ import annotations

import fcntl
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
NATIVE_MIN_INSTRUCTIONS = 500
COMPILE_FLAGS = ("-shared", "-fPIC")
#: gcc -O1 makes generated code ~1.5x faster but takes 25 s on the 0.8 MB of the
#: problem-2 controller (minutes on 3 MB): sources up to this size get -O1, larger -O0.
OPTIMIZE_MAX_SOURCE_BYTES = 300_000


def _cache_dir() -> Path:
    return Path(os.environ.get("RODLIFT_CACHE", Path.home() / ".cache" / "rodlift"))


_COMPILED: dict[tuple, tuple[ca.Function, ca.Function]] = {}


def compiled(
    fn: ca.Function,
    forward: bool = False,
    force: bool = False,
    optimize_max_instructions: int | None = None,
) -> ca.Function:
    """``fn`` as a native external function when worthwhile and possible, else ``fn``;
    the same object for the same ``fn`` within a process.

    ``forward``: also compile its first-order forward derivative (CasADi's
    ``fwd1_`` convention), which CasADi's integrators ask of their right-hand side.
    ``force``: compile even a small function. ``optimize_max_instructions``: also
    give -O1 to a source beyond ``OPTIMIZE_MAX_SOURCE_BYTES`` if ``fn`` has at most
    this many instructions (a caller that knows its function is worth the compile)."""
    key = (id(fn), forward, force, optimize_max_instructions)
    if key not in _COMPILED:  # keeps fn alive, so its id stays unique
        _COMPILED[key] = (fn, _compiled(fn, forward, force, optimize_max_instructions))
    return _COMPILED[key][1]


def _compiled(
    fn: ca.Function, forward: bool, force: bool, optimize_max_instructions: int | None
) -> ca.Function:
    if os.environ.get("RODLIFT_NATIVE", "1") == "0" or (
        not force and fn.n_instructions() < NATIVE_MIN_INSTRUCTIONS
    ):
        return fn
    compiler = shutil.which(os.environ.get("CC", "gcc"))
    if compiler is None:
        return fn
    gen = ca.CodeGenerator(f"{fn.name()}.c")
    gen.add(fn)
    if forward:
        gen.add(fn.forward(1))
    source = gen.dump()
    optimize = len(source) <= OPTIMIZE_MAX_SOURCE_BYTES or (
        optimize_max_instructions is not None and fn.n_instructions() <= optimize_max_instructions
    )
    flags = (*COMPILE_FLAGS, "-O1" if optimize else "-O0")
    salt = f"{ca.__version__} {compiler} {' '.join(flags)}"
    digest = hashlib.sha256((source + salt).encode()).hexdigest()[:20]
    library = _cache_dir() / f"{fn.name()}_{digest}.so"
    try:
        if not library.exists():
            library.parent.mkdir(parents=True, exist_ok=True)
            with open(library.with_suffix(".lock"), "w") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
                if not library.exists():  # another process may have built it meanwhile
                    _build([compiler, *flags], source, library)
        return ca.external(fn.name(), str(library))
    except (OSError, subprocess.CalledProcessError, RuntimeError) as exc:
        warnings.warn(
            f"native compilation of {fn.name()} failed ({exc}); using CasADi's VM", stacklevel=2
        )
        return fn


def _build(command: list[str], source: str, library: Path) -> None:
    with tempfile.TemporaryDirectory(dir=library.parent) as tmp:
        c_file = Path(tmp) / f"{library.stem}.c"
        c_file.write_text(source)
        out = Path(tmp) / library.name
        subprocess.run(
            [*command, "-o", str(out), str(c_file), "-lm"],
            check=True,
            capture_output=True,
        )
        os.replace(out, library)


class NumericFunction:
    """Numeric (float) evaluation of a CasADi function through a bound buffer.

    ``constants`` ({input index: value}) are written into the buffer once; a call
    then passes the other inputs only, in order. Arguments are arrays of the
    input's shape (column vectors may be flat); an argument with the rows of one
    column of a wider input is repeated across its columns (as for
    ``Function.map``). Outputs come back as flat arrays for column vectors and as
    (rows, columns) arrays otherwise; with ``views`` they are the buffer itself
    (valid until the next call: for callers that copy at once, e.g. Drake's
    ``SetFromVector``)."""

    def __init__(
        self,
        fn: ca.Function,
        native: bool = True,
        constants: dict[int, object] | None = None,
        views: bool = False,
    ):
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
        shapes = [fn.size_out(i) for i in range(fn.n_out())]
        self._out = [
            r if shape[1] == 1 else r.reshape(shape, order="F")
            for r, shape in zip(self._res, shapes, strict=True)
        ]
        self._views = views
        self._impl = impl  # keeps the buffer's function alive
        self._buffer, self._eval = impl.buffer()
        for i, arr in enumerate(self._args):
            self._buffer.set_arg(i, memoryview(arr))
        for i, arr in enumerate(self._res):
            self._buffer.set_res(i, memoryview(arr))
        for i, value in (constants or {}).items():
            self._set(self._args[i], value)
        self._free = [a for i, a in enumerate(self._args) if i not in (constants or {})]
        if views:  # the hot path of the Drake blocks: no checks, no copies
            self.__dict__["fast"] = self._fast_call()

    def _fast_call(self):
        """A call without checks; it holds ``self`` (the buffer must outlive it)."""
        evaluate, out, free = self._eval, self._out, self._free
        if len(free) == 1:
            (a,) = free

            def call(x, _owner=self):
                a[:] = x
                evaluate()
                return out

        elif len(free) == 2:
            a, b = free

            def call(x, y, _owner=self):
                a[:] = x
                b[:] = y
                evaluate()
                return out

        else:
            call = self.__call__
        return call

    @staticmethod
    def _set(dst: np.ndarray, src: object) -> None:
        flat = np.asarray(src, dtype=float).reshape(-1, order="F")
        if flat.size != dst.size and flat.size and dst.size % flat.size == 0:
            flat = np.tile(flat, dst.size // flat.size)
        dst[:] = flat

    def __call__(self, *args) -> list[np.ndarray]:
        for dst, src in zip(self._free, args, strict=True):
            if isinstance(src, np.ndarray) and src.size == dst.size and src.ndim == 1:
                dst[:] = src  # the hot path: a vector of the right size
            else:
                self._set(dst, src)
        self._eval()
        return self._out if self._views else [r.copy() for r in self._out]
