"""Reading the files that ``rbcsed`` commands read: one reader per format, one way to refuse a bad file.

Every reader refuses a missing file, a directory, an empty file, a file that is not what it claims to be (corrupt
or truncated), values of the wrong type, NaN or infinite numbers and missing columns or keys, with an
:class:`InputError` (a :class:`rbcsed.core.errors.ParameterError`, so the CLI prints it as one line and exits with
code 2)::

    rbcsed: error: fits/ck.json: key 'phim' = 'abc' is not allowed: must be of type number

The parsing itself is the libraries': PyYAML and :mod:`json` for documents, checked with :mod:`jsonschema`;
:func:`pandas.read_csv` and :func:`pandas.to_numeric` for CSV tables; :func:`numpy.loadtxt` for the
whitespace tables of LAMMPS (``fix ave/time`` series); MDAnalysis for LAMMPS data files and DCD trajectories, whose
frame count is checked against the DCD header and the file size (a DCD cut short is refused, not read as fewer
frames).

Readers:

- :func:`existing_file` -- the path names a readable, non-empty regular file;
- :func:`read_yaml`, :func:`read_json` -- a document, optionally a mapping, optionally checked against a JSON schema;
- :func:`read_csv` -- a table with named numeric (or text) columns, converted to float and checked finite;
- :func:`read_ave_time` -- the columns of a LAMMPS ``fix ave/time`` file by header name;
- :func:`open_trajectory` -- an MDAnalysis Universe of a DATA topology and a DCD, complete or refused.
"""

from __future__ import annotations

import math
import os
import struct
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from rbcsed.core.errors import ParameterError


class InputError(ParameterError):
    """A file a command reads is unusable: names the file, the field (key, column, row) and the reason."""

    def __init__(self, path, field: str | None, reason: str, value: Any = None, *, show_value: bool = False,
                 name: str | None = None):
        self.path = str(path)
        self.field = field
        self.reason = _one_line(reason)
        ParameterError.__init__(self, field or "file", value, self.reason)
        self.name = name or field or "file"
        if show_value:
            text = f"{self.path}: {field} = {value!r} is not allowed: {self.reason}"
        else:
            text = f"{self.path}: {field} {self.reason}" if field else f"{self.path}: {self.reason}"
        self.args = (_one_line(text),)

    def __str__(self) -> str:
        return self.args[0]


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


# --- files ----------------------------------------------------------------------------------------------------
def existing_file(path, what: str = "file") -> Path:
    """``path`` as a Path if it names a readable, non-empty regular file; else an :class:`InputError`.

    Parameters
    ----------
    path : str or os.PathLike
        The file to check.
    what : str, default "file"
        What the file is, for the error message (e.g. ``"topology"``).

    Returns
    -------
    pathlib.Path
        ``path`` as a Path.

    Raises
    ------
    ParameterError
        If ``path`` is None or empty (no path at all, so the error names ``what``, not a file).
    InputError
        If the file does not exist, is a directory or not a regular file, is not readable, or is empty.
    """
    if path is None or str(path) == "":
        raise ParameterError(what, path, "must be a file path")
    p = Path(path)
    if not p.exists():
        raise InputError(p, None, f"{what} does not exist")
    if p.is_dir():
        raise InputError(p, None, f"{what} is a directory, not a file")
    if not p.is_file():
        raise InputError(p, None, f"{what} is not a regular file")
    if not os.access(p, os.R_OK):
        raise InputError(p, None, f"{what} is not readable (permissions)")
    if p.stat().st_size == 0:
        raise InputError(p, None, f"{what} is empty")
    return p


def read_text(path, what: str = "file") -> str:
    """The text of a file, decoded as UTF-8 (:func:`existing_file` first).

    Parameters
    ----------
    path : str or os.PathLike
        The file to read.
    what : str, default "file"
        What the file is, for the error message.

    Returns
    -------
    str
        The file's content.

    Raises
    ------
    ParameterError
        If ``path`` is None or empty.
    InputError
        If the file is missing, a directory, not a regular file, unreadable or empty (:func:`existing_file`), or not
        UTF-8 text (a binary or corrupt file; the message names the first bad byte).
    """
    p = existing_file(path, what)
    data = p.read_bytes()
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(p, None, f"{what} is not a text file (byte {exc.start} is not UTF-8): corrupt?") from None


# --- documents: YAML and JSON ---------------------------------------------------------------------------------
def key_path(parts: Iterable) -> str:
    """The dotted key path of a place in a document: ``["sweep", "phi", 2]`` -> ``sweep.phi[2]``.

    Parameters
    ----------
    parts : iterable of str or int
        Mapping keys and list indices (int) from the top level down.

    Returns
    -------
    str
        Keys joined by ``.``, indices as ``[i]``; ``"(top level)"`` for no parts.
    """
    out = ""
    for part in parts:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def _refuse_non_finite(p: Path, data: Any, where: list) -> None:
    """NaN and inf anywhere in a document (YAML .nan/.inf, JSON NaN/Infinity) are refused, naming the key."""
    if isinstance(data, float) and not math.isfinite(data):
        raise InputError(p, f"key {key_path(where)}", "must be a finite number", data, show_value=True)
    if isinstance(data, dict):
        for k, v in data.items():
            _refuse_non_finite(p, v, where + [k])
    elif isinstance(data, list):
        for i, v in enumerate(data):
            _refuse_non_finite(p, v, where + [i])


def schema_reason(error) -> str:
    """What a JSON-schema rule allows at the failing place, in words (bounds, choices, constant, type, keys).

    Parameters
    ----------
    error : jsonschema.ValidationError

    Returns
    -------
    str
        E.g. ``must be >= 0``, ``must be one of ok, failed``, ``must be 1``.
    """
    s = error.schema if isinstance(error.schema, dict) else {}
    v = error.validator
    if v in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"):
        parts = []
        if "minimum" in s:
            parts.append(f">= {s['minimum']:g}")
        if "exclusiveMinimum" in s:
            parts.append(f"> {s['exclusiveMinimum']:g}")
        if "maximum" in s:
            parts.append(f"<= {s['maximum']:g}")
        if "exclusiveMaximum" in s:
            parts.append(f"< {s['exclusiveMaximum']:g}")
        return "must be " + " and ".join(parts)
    if v == "enum":
        return "must be one of " + ", ".join(str(x) for x in s["enum"])
    if v == "const":
        return f"must be {s['const']!r}"
    if v == "type":
        types = s["type"] if isinstance(s["type"], list) else [s["type"]]
        return "must be of type " + " or ".join(types)
    if v == "additionalProperties":
        allowed = ", ".join(sorted(s.get("properties", {})))
        return f"has unknown keys; allowed keys: {allowed}"
    if v == "required":
        return error.message
    if v == "minItems":
        return f"must have at least {s['minItems']} item(s)"
    if v == "uniqueItems":
        return "must not repeat a value"
    if v == "pattern":
        return f"must match {s['pattern']}"
    if v == "minLength":
        return "must not be empty"
    return error.message


def first_schema_error(data: Any, schema: dict):
    """The first violation of ``schema`` in key order.

    Parameters
    ----------
    data : Any
        A parsed document.
    schema : dict
        A JSON Schema, checked by the draft its ``$schema`` names (Draft 7 without one).

    Returns
    -------
    jsonschema.ValidationError or None
    """
    import jsonschema

    validator = jsonschema.validators.validator_for(schema, default=jsonschema.Draft7Validator)
    errors = sorted(validator(schema).iter_errors(data), key=lambda e: [str(p) for p in e.absolute_path])
    return errors[0] if errors else None


def check_schema(p, data: Any, schema: dict) -> None:
    """Raise an :class:`InputError` naming the key, its value and the rule for the first schema violation.

    Parameters
    ----------
    p : str or os.PathLike
        The file the document came from (named in the message).
    data : Any
        The parsed document.
    schema : dict
        A JSON schema (Draft 7).

    Raises
    ------
    InputError
        For the first violation (:func:`first_schema_error`): a required key missing, an unknown key (naming it
        and the allowed keys), or a value the rule does not allow (naming the key, the value and the rule).
    """
    err = first_schema_error(data, schema)
    if err is None:
        return
    if err.validator == "required":
        missing = [k for k in err.validator_value if isinstance(err.instance, dict) and k not in err.instance]
        where = key_path(list(err.absolute_path) + missing[:1])
        raise InputError(p, f"key {where}", "is missing (a required key)")
    if err.validator == "additionalProperties" and isinstance(err.instance, dict):
        unknown = sorted(set(err.instance) - set(err.schema.get("properties", {})))
        where = key_path(list(err.absolute_path) + unknown[:1])
        raise InputError(p, f"key {where}", schema_reason(err))
    raise InputError(p, f"key {key_path(err.absolute_path)}", schema_reason(err), err.instance, show_value=True)


def _yaml_reason(exc) -> str:
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    return f"is not valid YAML{where}: {problem}"


def _check_document(p: Path, data: Any, *, mapping: bool, schema: dict | None, what: str, finite: bool = True) -> Any:
    if mapping and not isinstance(data, dict):
        kind = "a list" if isinstance(data, list) else f"a {type(data).__name__}"
        raise InputError(p, None, f"{what} must hold a mapping (key: value) at the top level, not {kind}")
    if finite:
        _refuse_non_finite(p, data, [])
    if schema is not None:
        check_schema(p, data, schema)
    return data


def read_yaml(path, what: str = "YAML file", *, mapping: bool = True, schema: dict | None = None) -> Any:
    """A YAML (or JSON) document; with ``mapping`` it must be a mapping; with ``schema`` it must satisfy it.

    NaN and infinite numbers (YAML ``.nan``, ``.inf``) are refused anywhere in the document, naming the key.

    Parameters
    ----------
    path : str or os.PathLike
        The YAML file.
    what : str, default "YAML file"
        What the file is, for the error messages.
    mapping : bool, default True
        Require a mapping (key: value) at the top level.
    schema : dict, optional
        A JSON schema (Draft 7) the document must satisfy (:func:`check_schema`); default none.

    Returns
    -------
    Any
        The parsed document (a dict with ``mapping``).

    Raises
    ------
    ParameterError
        If ``path`` is None or empty.
    InputError
        If the file is unusable (:func:`read_text`), is not valid YAML (naming line and column), holds no document,
        is not a mapping with ``mapping``, holds a NaN or infinite number, or violates ``schema``.
    """
    import yaml

    p = existing_file(path, what)
    text = read_text(p, what)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise InputError(p, None, _yaml_reason(exc)) from None
    if data is None:
        raise InputError(p, None, f"{what} holds no document (only comments or blank lines)")
    return _check_document(p, data, mapping=mapping, schema=schema, what=what)


def read_json(path, what: str = "JSON file", *, mapping: bool = True, schema: dict | None = None,
              allow_non_finite: bool = False) -> Any:
    """A JSON document (NaN and Infinity refused unless ``allow_non_finite``: a record's "not measured").

    With ``mapping`` it must be a mapping; with ``schema`` it is checked by it.

    Parameters
    ----------
    path : str or os.PathLike
        The JSON file.
    what : str, default "JSON file"
        What the file is, for the error messages.
    mapping : bool, default True
        Require an object (mapping) at the top level.
    schema : dict, optional
        A JSON schema (Draft 7) the document must satisfy (:func:`check_schema`); default none.
    allow_non_finite : bool, default False
        Accept ``NaN`` and ``Infinity`` values (as float nan/inf).

    Returns
    -------
    Any
        The parsed document (a dict with ``mapping``).

    Raises
    ------
    ParameterError
        If ``path`` is None or empty.
    InputError
        If the file is unusable (:func:`read_text`), is not valid JSON (naming line and column, and hinting at a
        truncated file), is not a mapping with ``mapping``, holds NaN or Infinity without ``allow_non_finite``, or
        violates ``schema``.
    """
    import json

    p = existing_file(path, what)
    text = read_text(p, what)
    try:
        data = json.loads(text)  # NaN / Infinity parse; refused below by key unless allowed
    except json.JSONDecodeError as exc:
        hint = " (truncated?)" if exc.pos >= len(text.rstrip()) else ""
        raise InputError(p, None, f"is not valid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}{hint}"
                         ) from None
    return _check_document(p, data, mapping=mapping, schema=schema, what=what, finite=not allow_non_finite)


# --- tables: CSV ----------------------------------------------------------------------------------------------
def read_csv(path, what: str = "CSV file", *, numeric: Iterable[str] = (), optional_numeric: Iterable[str] = (),
             required: Iterable[str] = (), allow_missing: Iterable[str] = (), min_rows: int = 1):
    """A CSV table as a DataFrame (:func:`pandas.read_csv`), its numeric columns converted to float and checked.

    ``numeric`` columns must exist, ``optional_numeric`` may; both are converted with :func:`pandas.to_numeric`
    (a cell that is not a number, an empty cell -- e.g. of a short row -- and NaN/inf are refused, naming the
    column and the line), except that ``allow_missing`` columns may have empty cells (left NaN for the caller).
    ``required`` columns must exist (any type).

    Parameters
    ----------
    path : str or os.PathLike
        The CSV file (a header line, then the data rows; spaces after the commas are ignored).
    what : str, default "CSV file"
        What the file is, for the error messages.
    numeric : iterable of str, default ()
        Columns that must exist and hold finite numbers.
    optional_numeric : iterable of str, default ()
        Columns converted and checked like ``numeric`` if present.
    required : iterable of str, default ()
        Columns that must exist, of any type.
    allow_missing : iterable of str, default ()
        Numeric columns whose empty cells are allowed (left NaN).
    min_rows : int, default 1
        Minimum number of data rows.

    Returns
    -------
    pandas.DataFrame
        The table, column names stripped of spaces, the numeric columns as float64.

    Raises
    ------
    ParameterError
        If ``path`` is None or empty.
    InputError
        If the file is unusable or not text (:func:`read_text`), has no header line, is not a valid CSV table,
        lacks a ``required`` or ``numeric`` column, has fewer than ``min_rows`` data rows, or a numeric column holds
        a non-number, an empty cell (outside ``allow_missing``) or an infinite value (:func:`numeric_column`).
    """
    import pandas as pd

    p = existing_file(path, what)
    read_text(p, what)  # refuses binary / corrupt bytes with one line
    try:
        df = pd.read_csv(p, skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise InputError(p, None, f"{what} has no header line") from None
    except pd.errors.ParserError as exc:
        raise InputError(p, None, f"{what} is not a valid CSV table: {_one_line(exc)}") from None
    df.columns = [str(c).strip() for c in df.columns]
    numeric, optional_numeric = list(numeric), list(optional_numeric)
    for c in list(required) + numeric:
        if c not in df.columns:
            raise InputError(p, f"column {c}", f"is missing (columns: {', '.join(df.columns)})")
    if len(df) < min_rows:
        raise InputError(p, None, f"{what} has {len(df)} data rows, needs at least {min_rows}")
    allow = set(allow_missing)
    for c in numeric + [c for c in optional_numeric if c in df.columns]:
        df[c] = numeric_column(p, df, c, allow_missing=c in allow)
    return df


def numeric_column(p, df, column: str, *, allow_missing: bool = False):
    """``df[column]`` as float64: non-numbers, empty cells (unless ``allow_missing``) and NaN/inf refused.

    Parameters
    ----------
    p : str or os.PathLike
        The file the table came from (named in the message).
    df : pandas.DataFrame
        The table (:func:`pandas.read_csv`, header on line 1).
    column : str
        The column to convert; it must exist.
    allow_missing : bool, default False
        Leave empty cells as NaN instead of refusing them.

    Returns
    -------
    pandas.Series
        The column as float64.

    Raises
    ------
    InputError
        Naming the column and the file line (data row + 1 for the header) of the first cell that is not a
        number, is empty or NaN (unless ``allow_missing``), or is infinite.
    """
    import pandas as pd

    raw = df[column]
    values = pd.to_numeric(raw, errors="coerce").astype(float)
    bad = values.isna() & raw.notna()
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise InputError(p, f"column {column} line {i + 2}", "must be a number", raw.iloc[i], show_value=True,
                         name=f"column {column}")
    if not allow_missing and raw.isna().any():
        i = int(np.flatnonzero(raw.isna().to_numpy())[0])
        raise InputError(p, f"column {column} line {i + 2}", "is empty or NaN (a short row?); must be a number",
                         name=f"column {column}")
    inf = np.isinf(values.to_numpy())
    if inf.any():
        i = int(np.flatnonzero(inf)[0])
        raise InputError(p, f"column {column} line {i + 2}", "must be finite", raw.iloc[i], show_value=True,
                         name=f"column {column}")
    return values


# --- LAMMPS series (fix ave/time) ------------------------------------------------------------------------------
def read_ave_time(path, what: str = "time series", *, required: Iterable[str] = (),
                  step_column: str | None = "TimeStep", min_rows: int = 1) -> dict[str, np.ndarray]:
    """Columns of a LAMMPS ``fix ave/time`` (mode scalar) file by name (its last header comment line).

    Every row must have one number per header name (:func:`numpy.loadtxt` refuses short rows and non-numbers),
    every number finite, the ``required`` columns present, and ``step_column`` strictly increasing.

    Parameters
    ----------
    path : str or os.PathLike
        The ``fix ave/time`` output file (``# TimeStep name ...`` header comment, then whitespace-separated rows).
    what : str, default "time series"
        What the file is, for the error messages.
    required : iterable of str, default ()
        Column names that must be in the header.
    step_column : str or None, default "TimeStep"
        Column that must increase strictly from row to row, if present; None: no check.
    min_rows : int, default 1
        Minimum number of data rows (at least one in any case).

    Returns
    -------
    dict of str to numpy.ndarray
        One float array per header name, in file order.

    Raises
    ------
    ParameterError
        If ``path`` is None or empty.
    InputError
        If the file is unusable or not text (:func:`read_text`), has no header comment line, has a bad row (short
        or not numeric), fewer than ``min_rows`` data rows, a header naming more or fewer columns than the rows
        hold, a ``required`` column missing, a non-finite number, or a ``step_column`` that does not increase.
    """
    p = existing_file(path, what)
    text = read_text(p, what)
    names = None
    for line in text.splitlines():
        s = line.strip()
        if not s:
            continue
        if not s.startswith("#"):
            break
        names = s.lstrip("#").split()
    if not names:
        raise InputError(p, "header", "is missing: the file must start with a '# TimeStep ...' comment line")
    try:
        data = np.loadtxt(p, comments="#", ndmin=2, dtype=float)
    except ValueError as exc:
        raise InputError(p, None, f"{what} has a bad row: {_one_line(exc)}") from None
    if data.shape[0] < min_rows or data.size == 0:
        raise InputError(p, None, f"{what} has {data.shape[0]} data rows, needs at least {max(min_rows, 1)}")
    if data.shape[1] != len(names):
        raise InputError(p, "header", f"names {len(names)} columns ({' '.join(names)}) but the rows have "
                                      f"{data.shape[1]}")
    for c in required:
        if c not in names:
            raise InputError(p, f"column {c}", f"is missing (columns: {', '.join(names)})")
    finite = np.isfinite(data)
    if not finite.all():
        row, col = (int(v[0]) for v in np.nonzero(~finite))
        raise InputError(p, f"column {names[col]} data row {row + 1}", "must be finite", float(data[row, col]),
                         show_value=True, name=f"column {names[col]}")
    cols = {name: data[:, k] for k, name in enumerate(names)}
    if step_column and step_column in cols and cols[step_column].size > 1:
        steps = cols[step_column]
        back = np.flatnonzero(np.diff(steps) <= 0)
        if back.size:
            i = int(back[0])
            raise InputError(p, f"column {step_column} data row {i + 2}",
                             f"must increase from row to row ({steps[i]:g} then {steps[i + 1]:g})",
                             name=f"column {step_column}")
    return cols


# --- trajectories: LAMMPS data file + DCD ------------------------------------------------------------------------
def dcd_header_frames(p: Path) -> int | None:
    """The frame count (NSET) a DCD header declares (LAMMPS and MDAnalysis keep it up to date), or None.

    Parameters
    ----------
    p : pathlib.Path
        The DCD file.

    Returns
    -------
    int or None
        NSET from the first 12 bytes (either byte order), or None if the file does not start with a DCD (CORD)
        header.

    Raises
    ------
    OSError
        If the file cannot be opened.
    """
    with open(p, "rb") as fh:
        head = fh.read(12)
    for endian in "<>":
        if len(head) == 12:
            marker, magic, nset = struct.unpack(endian + "i4si", head)
            if marker == 84 and magic == b"CORD":
                return nset
    return None


def _quiet_mdanalysis():
    """MDAnalysis warns on stderr (and its readers complain at garbage collection after a failed open): silence."""
    import contextlib
    import sys
    import warnings

    @contextlib.contextmanager
    def ctx():
        hook = sys.unraisablehook
        sys.unraisablehook = lambda *_: None
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                yield
        finally:
            import gc

            gc.collect()
            sys.unraisablehook = hook

    return ctx()


def open_trajectory(topology, trajectory=None, *, atom_style: str = "id resid type x y z"):
    """``MDAnalysis.Universe`` of a membrane-only LAMMPS DATA file and (optionally) its DCD, or an InputError.

    The DCD must be complete: its size must be the header plus a whole number of frames, and that number must be
    the frame count the header declares (a run killed while writing leaves fewer).

    Parameters
    ----------
    topology : str or os.PathLike
        The topology file; a ``.data``, ``.lmp``, ``.dat`` or ``.lammps`` file is read as a LAMMPS DATA file,
        other suffixes by MDAnalysis's own format guess.
    trajectory : str or os.PathLike, optional
        The DCD trajectory; default none (the Universe of the topology only).
    atom_style : str, default "id resid type x y z"
        The DATA file's atom columns, as MDAnalysis's ``atom_style``.

    Returns
    -------
    MDAnalysis.Universe
        The topology with the trajectory loaded, if given.

    Raises
    ------
    ParameterError
        If ``topology`` is None or empty, or ``trajectory`` is an empty path.
    InputError
        If a file is missing, a directory, unreadable or empty, the topology cannot be read, the trajectory has no
        DCD header or does not fit the topology's atoms, or the DCD is truncated (not a whole number of frames, or
        fewer frames than its header declares).
    """
    import MDAnalysis as mda

    top = existing_file(topology, "topology")
    kwargs = {}
    if top.suffix.lower() in (".data", ".lmp", ".dat", ".lammps"):
        kwargs = {"topology_format": "DATA", "atom_style": atom_style}
    with _quiet_mdanalysis():
        try:
            u = mda.Universe(str(top), **kwargs)
        except Exception as exc:  # noqa: BLE001 - MDAnalysis raises many types for a bad file
            raise InputError(top, None, f"is not a readable LAMMPS data file (atom_style '{atom_style}'): "
                                        f"{type(exc).__name__}: {_one_line(exc)}") from None
        if trajectory is None:
            return u
        traj = existing_file(trajectory, "trajectory")
        if dcd_header_frames(traj) is None:
            raise InputError(traj, None, "is not a DCD file (no CORD header): corrupt or another format")
        try:
            u.load_new(str(traj), format="DCD")
        except Exception as exc:  # noqa: BLE001
            raise InputError(traj, None, f"is not a readable DCD of the topology's {u.atoms.n_atoms} atoms: "
                                         f"{type(exc).__name__}: {_one_line(exc)}") from None
    reader = u.trajectory
    f = reader._file
    size = traj.stat().st_size
    body = size - f._header_size - f._firstframesize
    declared = dcd_header_frames(traj)
    if body < 0 or (f._framesize and body % f._framesize):
        whole = 0 if body < 0 else 1 + body // f._framesize
        raise InputError(traj, None, f"is truncated: {size} bytes is not a whole number of frames (ends inside frame "
                                     f"{whole + 1}; the header declares {declared})")
    if declared and declared != reader.n_frames:
        raise InputError(traj, None, f"is truncated: holds {reader.n_frames} frames, its header declares {declared}")
    return u


__all__ = ["InputError", "existing_file", "read_text", "read_yaml", "read_json", "read_csv", "numeric_column",
           "read_ave_time", "open_trajectory", "check_schema", "schema_reason", "first_schema_error", "key_path",
           "dcd_header_frames"]
