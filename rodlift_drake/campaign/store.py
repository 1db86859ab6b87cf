"""The campaign folder: a working folder that resumes, and never loses a user's file.

Layout of ``DIR``::

    .rodlift-campaign.json   marker: this folder is a campaign folder; the files written
    parts/part-*.parquet     one file per finished batch (rows keyed by case key), each
                             written whole (a temporary name, then a rename)
    cases/<name>.yaml        each case's resolved scenario (``rodlift simulate`` runs it alone)
    results.parquet          one row per case of the current campaign
    campaign.yaml            the resolved campaign, with the package versions
    summary.json             the campaign's numbers (success rate, worst case, ...)
    report.html, figures/    the report and its PNGs

A folder is taken as a campaign folder if it does not exist, is empty, or holds
the marker; any other folder is refused before any work. Inside it nothing is
deleted, and a file of one of the names above that rodlift did not write is
refused, not replaced. The finished cases are those whose key appears in a part:
a rerun skips them. Every output file appears whole (written under a temporary
name and renamed); ``figures/`` is replaced as one folder; ``report.html`` is
written last, so it never refers to figures that are not there.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from rodlift_drake.errors import OutputPathError
from rodlift_drake.outputs import MANIFEST, check_output_directory, output_directory

MARKER = ".rodlift-campaign.json"
PARTS = "parts"
CASES = "cases"
FIGURES = "figures"
#: The files of the report set, in the order they are written.
REPORT_FILES = ("results.parquet", "campaign.yaml", "summary.json", "report.html")
CASE_HEADER = (
    "# written by rodlift sweep: one case of a campaign; run it alone with rodlift simulate\n"
)


def _atomic_write(path: Path, data: bytes) -> None:
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(name, 0o666 & ~mask)
        os.replace(name, path)
    except BaseException:
        Path(name).unlink(missing_ok=True)
        raise


class CampaignFolder:
    """A campaign folder (see the module doc); ``open`` checks and creates it."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self.parts = self.root / PARTS
        self.cases = self.root / CASES

    # --- opening ---------------------------------------------------------------------

    @classmethod
    def check(cls, out: str | Path) -> CampaignFolder:
        """Refuse ``out`` unless it is new, empty or a campaign folder (nothing written)."""
        root = Path(out)
        if root.exists() and not root.is_dir():
            raise OutputPathError(f"--out {root} is an existing file; give a folder")
        if root.is_dir() and not (root / MARKER).is_file():
            entries = sorted(p.name for p in root.iterdir())
            if entries:
                shown = ", ".join(entries[:3]) + (" ..." if len(entries) > 3 else "")
                raise OutputPathError(
                    f"--out {root} exists, holds {len(entries)} entries ({shown}) and is not a "
                    "campaign folder of rodlift sweep; choose a new or empty folder"
                )
        probe = root.absolute()
        while not probe.exists():
            probe = probe.parent
        if not os.access(probe, os.W_OK | os.X_OK):
            raise OutputPathError(f"--out {root}: no permission to write in {probe}")
        return cls(root)

    @classmethod
    def open(cls, out: str | Path) -> CampaignFolder:
        """``check``, then create the folder and its marker."""
        folder = cls.check(out)
        folder.parts.mkdir(parents=True, exist_ok=True)
        folder.cases.mkdir(exist_ok=True)
        if not (folder.root / MARKER).is_file():
            folder._write_marker({"written_by": "rodlift sweep", "files": [], "report_of": ""})
        return folder

    def marker(self) -> dict[str, Any]:
        try:
            data = json.loads((self.root / MARKER).read_text())
            return data if isinstance(data, dict) else {}
        except (OSError, ValueError):
            return {}

    def _write_marker(self, data: dict[str, Any]) -> None:
        _atomic_write(self.root / MARKER, (json.dumps(data, indent=1) + "\n").encode())

    # --- parts -----------------------------------------------------------------------

    def write_part(self, rows: Sequence[dict[str, Any]]) -> Path:
        """One batch's rows as ``parts/part-<digest of its keys>.parquet``, whole."""
        digest = hashlib.sha256(" ".join(r["key"] for r in rows).encode()).hexdigest()[:16]
        path = self.parts / f"part-{digest}.parquet"
        sink = pa.BufferOutputStream()
        pq.write_table(pa.Table.from_pylist(list(rows)), sink)
        _atomic_write(path, sink.getvalue().to_pybytes())
        return path

    def part_files(self) -> list[Path]:
        return sorted(self.parts.glob("part-*.parquet"))

    def finished(self) -> dict[str, dict[str, Any]]:
        """Every finished case's row by key (a key found twice keeps its first row)."""
        rows: dict[str, dict[str, Any]] = {}
        for path in self.part_files():
            try:
                table = pq.read_table(path)
            except (OSError, pa.ArrowInvalid):
                continue  # not one of ours, or damaged: its cases run again
            for row in table.to_pylist():
                if isinstance(row.get("key"), str):
                    rows.setdefault(row["key"], row)
        return rows

    # --- cases -----------------------------------------------------------------------

    def case_path(self, name: str) -> Path:
        return self.cases / f"{name}.yaml"

    def write_cases(self, cases: Iterable[Any]) -> None:
        """Each case's scenario as ``cases/<name>.yaml`` (skipped when already
        identical); a file there that rodlift did not write is refused."""
        import yaml

        dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
        for case in cases:
            path = self.case_path(case.name)
            text = CASE_HEADER + yaml.dump(
                case.scenario, Dumper=dumper, sort_keys=False, default_flow_style=None
            )
            if path.exists():
                old = path.read_bytes().decode(errors="replace")
                if old == text:
                    continue
                if not old.startswith(CASE_HEADER):
                    raise OutputPathError(
                        f"{path} exists and was not written by rodlift sweep; move it away"
                    )
            _atomic_write(path, text.encode())

    # --- the report set --------------------------------------------------------------

    def _owned(self, name: str) -> None:
        path = self.root / name
        if path.exists() and name not in self.marker().get("files", []):
            raise OutputPathError(
                f"{path} exists and was not written by rodlift sweep; move it away"
            )
        if path.is_dir():
            raise OutputPathError(f"{path} is a folder; rodlift sweep writes a file there")

    def check_report(self) -> None:
        """Refuse, before any work, a report file that rodlift did not write."""
        for name in REPORT_FILES:
            self._owned(name)
        figures = self.root / FIGURES
        if figures.exists() and not (figures / MANIFEST).is_file():
            if not figures.is_dir() or any(figures.iterdir()):
                raise OutputPathError(
                    f"{figures} exists and was not written by rodlift sweep; move it away"
                )
        if figures.is_dir():
            check_output_directory(figures, what="figures folder")

    def report_is_current(self, digest: str) -> bool:
        """Whether the report set on disk was made from exactly these rows."""
        marker = self.marker()
        return marker.get("report_of") == digest and all(
            (self.root / n).is_file() for n in REPORT_FILES
        )

    def write_report(
        self, files: dict[str, bytes], figures: dict[str, bytes], digest: str
    ) -> list[str]:
        """Write ``figures`` (one folder, replaced whole), then ``files`` in the order
        of ``REPORT_FILES`` (``report.html`` last); return what was written."""
        self.check_report()
        with output_directory(self.root / FIGURES, what="figures folder") as stage:
            mask = os.umask(0)
            os.umask(mask)
            os.chmod(stage, 0o777 & ~mask)
            for name, data in figures.items():
                (stage / name).write_bytes(data)
        marker = self.marker()
        owned = sorted(set(marker.get("files", [])) | set(files))
        marker.update(files=owned, report_of="")
        self._write_marker(marker)
        for name in REPORT_FILES:
            if name in files:
                _atomic_write(self.root / name, files[name])
        marker["report_of"] = digest
        self._write_marker(marker)
        return [n for n in REPORT_FILES if n in files] + [f"{FIGURES}/{n}" for n in figures]


def rows_digest(rows: Iterable[dict[str, Any]], extra: str = "") -> str:
    """A digest of a set of rows (which cases, and what they gave)."""
    text = json.dumps(sorted(rows, key=lambda r: r["key"]), sort_keys=True, default=str)
    return hashlib.sha256((text + extra).encode()).hexdigest()[:20]
