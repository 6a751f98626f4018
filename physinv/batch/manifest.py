"""The batch manifest: one trial per row, CSV or YAML (see docs/batch.md).

Columns (CSV header, or YAML keys):

* ``id`` (required, unique): letters, digits, ``_``, ``-``, ``.``; names the trial's output folder.
* inputs, one of: ``problem`` (a problem file ``.npz``), or ``model`` + ``coordinates`` with optional
  ``external_loads``, ``emg`` and ``function_based_paths`` (OpenSim inputs, imported in the worker),
  or ``model`` + ``c3d`` (a lab's C3D trial, as ``physinv import --c3d``: markers -> OpenSim IK,
  force plates -> external loads, analog EMG) with optional ``ik_tasks`` (IKTaskSet .xml),
  ``coordinates`` (a given IK .mot instead of solving IK), ``emg`` and ``function_based_paths``; no
  ``external_loads`` then.
  Relative paths are relative to the manifest's folder.
* ``output`` (optional): the trial's output folder, relative to the batch's ``--out`` folder
  (default ``trials/<id>-<key>``).
* options (optional, see :mod:`physinv.batch.options`): objective, actuator_weight, emg_weight,
  activation, smoothing, time_constants, scheme, initial, order, phases, reserves, seed,
  contraction, t0, t1, sample_rate, import_rate, lowpass, model_processing, emg_map, time_limit.

A YAML manifest is either a list of trials or ``{defaults: {...options}, trials: [...]}``; a
trial's own values override the defaults. Unknown columns, duplicated ids or columns, and bad
values are errors naming the manifest, its line (CSV) or trial number (YAML), and the column.
"""
from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from physinv.batch.options import build_settings, parse_options
from physinv.errors import PhysinvInputError
from physinv.options import MANIFEST_KEYS as OPTIONS

INPUT_COLUMNS = ("problem", "model", "coordinates", "external_loads", "emg", "function_based_paths", "c3d", "ik_tasks")
COLUMNS = ("id",) + INPUT_COLUMNS + ("output",) + tuple(OPTIONS)
_ID = re.compile(r"^[A-Za-z0-9_.-]{1,100}$")


@dataclass(frozen=True)
class TrialSpec:
    """One manifest row, checked: where it came from, its input files and its options."""

    id: str
    where: str  # "manifest.csv, line 3 (id 'walk1')": for error messages
    problem: Path | None = None
    model: Path | None = None
    coordinates: Path | None = None
    external_loads: Path | None = None
    emg: Path | None = None
    function_based_paths: Path | None = None
    c3d: Path | None = None
    ik_tasks: Path | None = None
    output: Path | None = None
    options: Mapping[str, Any] = field(default_factory=dict)

    @property
    def kind(self) -> str:
        """'problem' (a problem file) or 'opensim' (model + coordinates)."""
        return "problem" if self.problem is not None else "opensim"

    def inputs(self) -> dict[str, Path]:
        """The input files by role (problem | model, coordinates, external_loads, emg, function_based_paths | model,
        c3d, ik_tasks, coordinates, emg)."""
        return {k: getattr(self, k) for k in INPUT_COLUMNS if getattr(self, k) is not None}


def read_manifest(path: str | Path) -> list[TrialSpec]:
    """Read and check a CSV (``.csv``) or YAML (``.yaml``/``.yml``) manifest; raise PhysinvInputError."""
    p = Path(path)
    if not p.is_file():
        raise PhysinvInputError(f"manifest not found: {p}")
    suffix = p.suffix.lower()
    try:
        text = p.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise PhysinvInputError(f"manifest {p} is not readable UTF-8 text: {exc}") from None
    if suffix == ".csv":
        rows = _csv_rows(p, text)
    elif suffix in (".yaml", ".yml"):
        rows = _yaml_rows(p, text)
    else:
        raise PhysinvInputError(f"manifest {p}: expected a .csv, .yaml or .yml file")
    if not rows:
        raise PhysinvInputError(f"manifest {p} lists no trials")
    specs = [_spec(p, where, raw) for where, raw in rows]
    seen: dict[str, str] = {}
    outputs: dict[str, str] = {}
    for s in specs:
        low = s.id.lower()
        if low in seen:
            raise PhysinvInputError(f"{s.where}: id {s.id!r} is used twice (also at {seen[low]}); ids must be "
                                    "unique (ignoring case: they name output folders)")
        seen[low] = s.where
        if s.output is not None:
            key = str(s.output).rstrip("/")
            if key in outputs:
                raise PhysinvInputError(f"{s.where}: output folder {key!r} is also used at {outputs[key]}")
            outputs[key] = s.where
    return specs


def _csv_rows(p: Path, text: str) -> list[tuple[str, dict[str, Any]]]:
    lines = [ln if not ln.lstrip().startswith("#") else "" for ln in text.splitlines()]
    reader = csv.reader(io.StringIO("\n".join(lines)))
    header: list[str] | None = None
    rows = []
    try:
        for cells in reader:
            if not any(c.strip() for c in cells):
                continue
            if header is None:
                header = [c.strip() for c in cells]
                dups = sorted({c for c in header if header.count(c) > 1})
                if dups:
                    raise PhysinvInputError(f"manifest {p}, line {reader.line_num}: duplicated column(s) {dups}")
                _check_columns(p, f"line {reader.line_num}", header)
                continue
            where = f"manifest {p}, line {reader.line_num}"
            if len(cells) > len(header):
                raise PhysinvInputError(f"{where}: {len(cells)} cells but {len(header)} columns in the header")
            rows.append((where, dict(zip(header, (c.strip() for c in cells)))))
    except csv.Error as exc:
        raise PhysinvInputError(f"manifest {p}, line {reader.line_num}: not valid CSV ({exc})") from None
    if header is None:
        raise PhysinvInputError(f"manifest {p} is empty: expected a header line such as 'id,problem'")
    return rows


def _yaml_rows(p: Path, text: str) -> list[tuple[str, dict[str, Any]]]:
    import yaml

    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise PhysinvInputError(f"manifest {p} is not valid YAML: {exc}") from None
    defaults: Mapping[str, Any] = {}
    if isinstance(doc, Mapping):
        extra = sorted(set(doc) - {"defaults", "trials"})
        if extra:
            raise PhysinvInputError(f"manifest {p}: unknown top-level key(s) {extra}; expected 'defaults' and 'trials'")
        defaults = doc.get("defaults") or {}
        if not isinstance(defaults, Mapping):
            raise PhysinvInputError(f"manifest {p}: 'defaults' must be a mapping of options")
        bad = sorted(set(map(str, defaults)) - set(OPTIONS))
        if bad:
            raise PhysinvInputError(f"manifest {p}: 'defaults' has unknown option(s) {bad}; options are {sorted(OPTIONS)}")
        doc = doc.get("trials")
    if doc is None:
        return []
    if not isinstance(doc, list):
        raise PhysinvInputError(f"manifest {p}: expected a list of trials (or 'trials:' with a list)")
    rows = []
    for i, item in enumerate(doc, 1):
        where = f"manifest {p}, trial {i}"
        if not isinstance(item, Mapping):
            raise PhysinvInputError(f"{where}: expected a mapping such as {{id: walk1, problem: walk1.npz}}, got {item!r}")
        item = {str(k): v for k, v in item.items()}
        _check_columns(p, f"trial {i}", list(item))
        rows.append((where, {**{str(k): v for k, v in defaults.items()}, **item}))
    return rows


def _check_columns(p: Path, where: str, names: list[str]) -> None:
    unknown = [c for c in names if c not in COLUMNS]
    if unknown:
        raise PhysinvInputError(f"manifest {p}, {where}: unknown column(s) {unknown}; known columns are "
                                f"{', '.join(COLUMNS)}")
    if "id" not in names:
        raise PhysinvInputError(f"manifest {p}, {where}: the 'id' column is required")


def _path(base: Path, value: Any, where: str) -> Path | None:
    if value is None or (isinstance(value, str) and not value.strip()):
        return None
    if not isinstance(value, str):
        raise PhysinvInputError(f"{where}: expected a file path, got {value!r}")
    q = Path(value.strip()).expanduser()
    return q if q.is_absolute() else base / q


def _spec(p: Path, where: str, raw: Mapping[str, Any]) -> TrialSpec:
    tid = raw.get("id")
    if isinstance(tid, bool) or not isinstance(tid, (str, int, type(None))):
        raise PhysinvInputError(f"{where}: id {tid!r} is not a name (YAML reads yes/no/on/off/true/false as booleans "
                                "and [..]/{..} as lists/mappings): quote it, e.g. id: 'yes'")
    tid = "" if tid is None else str(tid).strip()
    if not _ID.match(tid) or tid in (".", ".."):
        raise PhysinvInputError(f"{where}: id {tid!r} must be 1-100 letters, digits, '_', '-' or '.' "
                                "(it names the trial's output folder)")
    where = f"{where} (id {tid!r})"
    base = p.resolve().parent
    files = {k: _path(base, raw.get(k), f"{where}, column {k!r}") for k in INPUT_COLUMNS}
    if files["problem"] is not None:
        extra = [k for k in INPUT_COLUMNS[1:] if files[k] is not None]
        if extra:
            raise PhysinvInputError(f"{where}: give either 'problem' or OpenSim inputs, not both (also has {extra})")
    elif files["c3d"] is not None:
        if files["model"] is None:
            raise PhysinvInputError(f"{where}: column 'c3d' needs the 'model' (.osim) too")
        if files["external_loads"] is not None:
            raise PhysinvInputError(f"{where}: a C3D trial's external loads come from its force plates; leave "
                                    "'external_loads' empty (or give 'coordinates' + 'external_loads' without 'c3d')")
    elif files["ik_tasks"] is not None:
        raise PhysinvInputError(f"{where}: column 'ik_tasks' (IK marker weights) applies to a 'c3d' trial only")
    elif files["model"] is None or files["coordinates"] is None:
        raise PhysinvInputError(f"{where}: needs 'problem' (a problem file .npz), both 'model' and 'coordinates', "
                                "or 'model' and 'c3d' (a C3D trial)")
    out = raw.get("output")
    output = None
    if out is not None and not (isinstance(out, str) and not out.strip()):
        output = Path(str(out).strip()).expanduser()
    options = parse_options({k: v for k, v in raw.items() if k in OPTIONS}, where)
    if files["problem"] is not None:
        bad = [k for k, v in options.items() if OPTIONS[k].kind == "import"]
        if bad:
            raise PhysinvInputError(f"{where}: option(s) {bad} apply to OpenSim inputs only, not to a problem file")
    build_settings(options, where)  # bad settings values are manifest errors, found before anything runs
    return TrialSpec(id=tid, where=where, output=output, options=options, **files)
