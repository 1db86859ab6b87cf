"""Write the offline fallback inventories of ``docs/conf.py``'s ``intersphinx_mapping``.

The documentation build first fetches each project's real ``objects.inv`` from its
site. Without network access (the machines this project runs on have none) it
falls back to the files written here, which list only the objects that these
pages and rodlift's docstrings refer to, under the same URLs as the real
inventories. Run after adding a reference to an object of another project::

    python docs/_inventories/make_inventories.py

The URL patterns are those of the projects' Sphinx builds: NumPy
(``reference/generated/<name>.html``), pydrake (one page per module,
``<module>.html#<name>``), python-control 0.10.2 (``generated/<name>.html``) and
Python 3.11 (entries copied from the ``objects.inv`` that Debian's
``python3.11-doc`` installs, when it is present; the table below otherwise).
"""

from __future__ import annotations

import zlib
from pathlib import Path

HERE = Path(__file__).resolve().parent
PYTHON_INVENTORY = Path("/usr/share/doc/python3.11/html/objects.inv")

# (name, domain:role, uri) per project; "$" in a uri stands for the name.
PYTHON = [
    ("pathlib.Path", "py:class", "library/pathlib.html#$"),
    ("collections.abc.Iterator", "py:class", "library/collections.abc.html#$"),
    ("collections.abc.Mapping", "py:class", "library/collections.abc.html#$"),
    ("collections.abc.Sequence", "py:class", "library/collections.abc.html#$"),
    ("collections.abc.Callable", "py:class", "library/collections.abc.html#$"),
    ("argparse.ArgumentParser", "py:class", "library/argparse.html#$"),
    ("argparse.Namespace", "py:class", "library/argparse.html#$"),
    ("argparse.RawDescriptionHelpFormatter", "py:class", "library/argparse.html#$"),
    ("argparse.ArgumentDefaultsHelpFormatter", "py:class", "library/argparse.html#$"),
    ("typing.Any", "py:data", "library/typing.html#$"),
    ("types.ModuleType", "py:class", "library/types.html#$"),
    ("contextlib.contextmanager", "py:function", "library/contextlib.html#$"),
    ("Exception", "py:exception", "library/exceptions.html#$"),
    ("ValueError", "py:exception", "library/exceptions.html#$"),
    ("RuntimeError", "py:exception", "library/exceptions.html#$"),
    ("NotImplementedError", "py:exception", "library/exceptions.html#$"),
    ("KeyboardInterrupt", "py:exception", "library/exceptions.html#$"),
    ("float", "py:class", "library/functions.html#$"),
    ("int", "py:class", "library/functions.html#$"),
    ("bool", "py:class", "library/functions.html#$"),
    ("str", "py:class", "library/stdtypes.html#$"),
    ("dict", "py:class", "library/stdtypes.html#$"),
    ("list", "py:class", "library/stdtypes.html#$"),
    ("tuple", "py:class", "library/stdtypes.html#$"),
    ("object", "py:class", "library/functions.html#$"),
]
NUMPY = [
    ("numpy.ndarray", "py:class", "reference/generated/$.html#$"),
    ("numpy.savez", "py:function", "reference/generated/$.html#$"),
    ("numpy.load", "py:function", "reference/generated/$.html#$"),
]
_FW = "pydrake.systems.framework"
PYDRAKE = [
    (f"{_FW}.{n}", "py:class", f"{_FW}.html#$")
    for n in (
        "System",
        "LeafSystem",
        "Diagram",
        "DiagramBuilder",
        "Context",
        "ContinuousState",
        "InputPort",
        "OutputPort",
    )
] + [
    ("pydrake.systems.analysis.Simulator", "py:class", "pydrake.systems.analysis.html#$"),
    ("pydrake.systems.primitives.Linearize", "py:function", "pydrake.systems.primitives.html#$"),
    (
        "pydrake.systems.primitives.FirstOrderTaylorApproximation",
        "py:function",
        "pydrake.systems.primitives.html#$",
    ),
    ("pydrake.systems.primitives.LinearSystem", "py:class", "pydrake.systems.primitives.html#$"),
    ("pydrake.systems.primitives.VectorLogSink", "py:class", "pydrake.systems.primitives.html#$"),
    ("pydrake.trajectories.Trajectory", "py:class", "pydrake.trajectories.html#$"),
    ("pydrake.trajectories.PiecewisePolynomial", "py:class", "pydrake.trajectories.html#$"),
    ("pydrake.trajectories.BsplineTrajectory", "py:class", "pydrake.trajectories.html#$"),
    ("pydrake.autodiffutils.AutoDiffXd", "py:class", "pydrake.autodiffutils.html#$"),
    ("pydrake.multibody.plant.MultibodyPlant", "py:class", "pydrake.multibody.plant.html#$"),
]
CONTROL = [
    ("control.ss", "py:function", "generated/$.html#$"),
    ("control.damp", "py:function", "generated/$.html#$"),
    ("control.poles", "py:function", "generated/$.html#$"),
    ("control.StateSpace", "py:class", "generated/$.html#$"),
    ("control.StateSpace.poles", "py:method", "generated/control.StateSpace.html#$"),
]

PROJECTS = {
    "python": ("Python", "3.11", PYTHON),
    "numpy": ("NumPy", "stable", NUMPY),
    "pydrake": ("pydrake", "1.51", PYDRAKE),
    "control": ("Python Control Systems Library", "0.10.2", CONTROL),
}


def _python_from_installed(entries):
    """The same names with the URIs of the installed Python inventory, if any."""
    if not PYTHON_INVENTORY.is_file():
        return entries
    import posixpath

    from sphinx.util.inventory import InventoryFile

    with PYTHON_INVENTORY.open("rb") as f:
        inv = InventoryFile.load(f, "", posixpath.join)
    out = []
    for name, role, uri in entries:
        item = inv.get(role, {}).get(name) if hasattr(inv, "get") else None
        if item is None:
            try:
                item = inv[role][name]
            except (KeyError, TypeError):
                item = None
        found = getattr(item, "uri", None) if item is not None else None
        out.append((name, role, found.lstrip("/") if found else uri.replace("$", name)))
    return out


def write(path: Path, project: str, version: str, entries) -> None:
    lines = []
    for name, role, uri in sorted(entries):
        uri = uri.replace("$", name)
        lines.append(f"{name} {role} 1 {uri} -")
    header = (
        "# Sphinx inventory version 2\n"
        f"# Project: {project}\n"
        f"# Version: {version}\n"
        "# The remainder of this file is compressed using zlib.\n"
    )
    body = zlib.compress(("\n".join(lines) + "\n").encode())
    path.write_bytes(header.encode() + body)


def main() -> None:
    for key, (project, version, entries) in PROJECTS.items():
        if key == "python":
            entries = _python_from_installed(entries)
        write(HERE / f"{key}.inv", project, version, entries)
        print(f"wrote {HERE / (key + '.inv')} ({len(entries)} objects)")


if __name__ == "__main__":
    main()
