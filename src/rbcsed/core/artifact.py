"""Typed workflow artifacts: one dataclass per JSON file that a workflow stage writes and a later one reads.

An artifact class is a dataclass that also derives from :class:`Artifact`. It declares

* ``SCHEMA``: the file name of its JSON Schema (draft 2020-12), shipped as package data in ``rbcsed/schemas``;
* ``SCHEMA_VERSION``: an integer written into every document as ``"schema_version"`` (raised whenever a field is
  added, removed or renamed; a reader accepts its own version only);
* ``WHAT``: how error messages name the document (``"percolation record"``).

Conventions, the same for every artifact:

* ``to_json()`` returns a **dict ready for** :func:`json.dump` (plain Python types; ``schema_version`` first, then
  every field in declaration order). A number that is not finite ("not determined", NaN) is written ``null``.
* ``from_json(data, source=...)`` validates ``data`` (a parsed document) against the schema and builds the object;
  ``null`` in a field declared ``float`` becomes NaN, in a field declared ``... | None`` it stays None.
* Every field is written and every field is required: a reader never guesses a missing or misspelled key, it
  refuses the document with an :class:`rbcsed.core.inputs.InputError` naming the file and the key.
* ``read(path)`` / ``write(path)`` / ``dumps()`` wrap these for files and stdout; what is written is validated
  first, so no invalid artifact leaves a writer.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

SCHEMA_PACKAGE = "rbcsed"
SCHEMA_FOLDER = "schemas"


@functools.cache
def load_schema(name: str) -> dict:
    """The JSON Schema ``name`` shipped in ``rbcsed/schemas`` (read once).

    Parameters
    ----------
    name : str
        File name, e.g. ``"percolation.schema.json"``.

    Returns
    -------
    dict
        The parsed schema (do not modify: it is cached).
    """
    text = resources.files(SCHEMA_PACKAGE).joinpath(SCHEMA_FOLDER, name).read_text(encoding="utf-8")
    return json.loads(text)


def json_value(value: Any) -> Any:
    """``value`` as plain JSON data: numpy scalars and arrays as Python numbers and lists, tuples as lists, a
    non-finite float as None, an object with a ``to_json()`` method as its ``to_json()``.

    Parameters
    ----------
    value : Any
        A field value.

    Returns
    -------
    Any
        Data :func:`json.dumps` writes without a ``default`` and without NaN or Infinity.
    """
    if hasattr(value, "to_json") and not isinstance(value, type):
        return value.to_json()
    if isinstance(value, dict):
        return {str(k): json_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_value(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_value(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def fields_from_json(cls, data: dict) -> dict:
    """Constructor arguments of the dataclass ``cls`` from a document that holds every field: ``null`` becomes NaN
    in a field declared ``float`` and stays None in any other.

    Parameters
    ----------
    cls : type
        A dataclass.
    data : dict
        The document (already checked, e.g. by the enclosing artifact's schema).

    Returns
    -------
    dict
        ``{field name: value}`` for every field of ``cls``.
    """
    kwargs = {}
    for f in dataclasses.fields(cls):
        value = data[f.name]
        kwargs[f.name] = math.nan if value is None and f.type in ("float", float) else value
    return kwargs


class Artifact:
    """Base of the artifact dataclasses (module docstring): ``to_json``, ``from_json``, ``validate``, ``read``,
    ``write``, ``dumps``. Subclasses set ``SCHEMA``, ``SCHEMA_VERSION`` and ``WHAT``; a field that is itself
    structured overrides :meth:`_fields_to_json` / :meth:`_fields_from_json`."""

    SCHEMA: str = ""
    SCHEMA_VERSION: int = 0
    WHAT: str = "artifact"

    # --- the document ----------------------------------------------------------------------------------------------
    def _fields_to_json(self) -> dict:
        """The fields as JSON data (after ``schema_version``); default: every field, in declaration order."""
        return {f.name: json_value(getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def _fields_from_json(cls, data: dict) -> dict:
        """Constructor arguments from a validated document; default: :func:`fields_from_json`."""
        return fields_from_json(cls, data)

    def to_json(self) -> dict:
        """The artifact as a dict ready for :func:`json.dump`.

        Returns
        -------
        dict
            ``{"schema_version": SCHEMA_VERSION, <field>: <value>, ...}``; non-finite numbers as None.
        """
        return {"schema_version": self.SCHEMA_VERSION, **self._fields_to_json()}

    @classmethod
    def schema(cls) -> dict:
        """The artifact's JSON Schema (:func:`load_schema` of ``SCHEMA``)."""
        return load_schema(cls.SCHEMA)

    @classmethod
    def validate(cls, data: Any, *, source: str | Path = "JSON document") -> None:
        """Check a document against the artifact's schema.

        Parameters
        ----------
        data : Any
            A parsed JSON document.
        source : str or Path
            The file (or stream) it came from, named in the error.

        Raises
        ------
        rbcsed.core.inputs.InputError
            If ``data`` is not a mapping, holds a NaN or infinite number, or breaks the schema (the message names
            ``source`` and the first failing key: missing, unknown, of the wrong type or out of range).
        """
        from rbcsed.core.inputs import InputError, _refuse_non_finite, check_schema

        if not isinstance(data, dict):
            raise InputError(source, None, f"{cls.WHAT} must hold a mapping (key: value) at the top level, not "
                                           f"{type(data).__name__}")
        _refuse_non_finite(Path(str(source)), data, [])
        check_schema(source, data, cls.schema())

    @classmethod
    def from_json(cls, data: Any, *, source: str | Path = "JSON document"):
        """Build the artifact from a parsed document, after :meth:`validate`.

        Parameters
        ----------
        data : Any
            A parsed JSON document, as ``to_json()`` returns it.
        source : str or Path
            The file (or stream) it came from, named in an error.

        Returns
        -------
        Artifact
            An instance of the class it is called on.

        Raises
        ------
        rbcsed.core.inputs.InputError
            If the document does not validate (see :meth:`validate`).
        """
        cls.validate(data, source=source)
        return cls(**cls._fields_from_json(data))

    # --- files and streams -----------------------------------------------------------------------------------------
    @classmethod
    def read(cls, path: str | Path):
        """Read and validate the artifact written at ``path``.

        Parameters
        ----------
        path : str or Path
            A JSON file written by :meth:`write` (or a command's ``--json`` output).

        Returns
        -------
        Artifact
            An instance of the class it is called on.

        Raises
        ------
        rbcsed.core.inputs.InputError
            If the file is missing, empty, not JSON, or does not validate.
        """
        from rbcsed.core.inputs import read_json

        return cls.from_json(read_json(path, cls.WHAT), source=path)

    def dumps(self, indent: int | None = None) -> str:
        """The validated JSON text of ``to_json()`` (one line unless ``indent``).

        Parameters
        ----------
        indent : int, optional
            Indentation of :func:`json.dumps`.

        Returns
        -------
        str
            The document, without a trailing newline.

        Raises
        ------
        rbcsed.core.inputs.InputError
            If the object does not make a valid document (a bug in its producer).
        """
        doc = self.to_json()
        self.validate(doc, source=f"{self.WHAT} being written")
        return json.dumps(doc, indent=indent, allow_nan=False)

    def write(self, path: str | Path, indent: int | None = 2) -> Path:
        """Write the validated document atomically (temporary file in the same folder, then rename).

        Parameters
        ----------
        path : str or Path
            The file to write.
        indent : int, optional
            Indentation of :func:`json.dumps` (default 2).

        Returns
        -------
        Path
            ``path``.

        Raises
        ------
        rbcsed.core.inputs.InputError
            If the object does not make a valid document.
        OSError
            If the file cannot be written.
        """
        path = Path(path)
        text = self.dumps(indent) + "\n"
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
        return path



class LabelledArtifact(Artifact):
    """An artifact with a ``labels`` field (a dict of scalars: ``kind``, ``seed``, ``epsilon_kBT``, ...) that its
    JSON writes flat, after the declared fields, as table columns are: every declared field is required, every
    other key of the document is a label."""

    def _fields_to_json(self) -> dict:
        doc = super()._fields_to_json()
        labels = doc.pop("labels")
        doc.update({k: v for k, v in labels.items() if k not in doc and k != "schema_version"})
        return doc

    @classmethod
    def _fields_from_json(cls, data: dict) -> dict:
        names = {f.name for f in dataclasses.fields(cls)} - {"labels"}
        kwargs = super()._fields_from_json({**data, "labels": None})
        kwargs["labels"] = {k: v for k, v in data.items() if k not in names and k != "schema_version"}
        return kwargs

def kind_of(path: str | Path, classes):
    """The artifact class among ``classes`` whose schema the JSON file at ``path`` satisfies.

    A document is sorted by what it holds, never by its file or folder name. The schemas are strict (every field
    required, no other key), so at most one class of a workflow stage matches.

    Parameters
    ----------
    path : str or Path
        A JSON file written by an artifact's :meth:`Artifact.write`.
    classes : sequence of type
        The :class:`Artifact` subclasses the file may be.

    Returns
    -------
    type
        The first class of ``classes`` that validates the document.

    Raises
    ------
    rbcsed.core.inputs.InputError
        If the file is unusable or not JSON, or no class of ``classes`` validates it (the message names the file
        and the kinds it was expected to be).
    """
    from rbcsed.core.inputs import InputError, read_json

    data = read_json(path, "workflow artifact")
    for cls in classes:
        try:
            cls.validate(data, source=path)
        except InputError:
            continue
        return cls
    raise InputError(path, None, "is none of the expected artifacts ("
                                 + ", ".join(f"{c.WHAT} v{c.SCHEMA_VERSION}" for c in classes) + ")")


def split_by_kind(paths, classes) -> dict:
    """Sort JSON artifact files by their kind (:func:`kind_of`).

    Parameters
    ----------
    paths : iterable of str or Path
        JSON files, each one of ``classes``.
    classes : sequence of type
        The :class:`Artifact` subclasses expected.

    Returns
    -------
    dict
        ``{cls: [Path, ...]}`` for every class of ``classes`` (an empty list if none matched), in input order.

    Raises
    ------
    rbcsed.core.inputs.InputError
        If a file is none of ``classes`` (:func:`kind_of`).
    """
    out = {cls: [] for cls in classes}
    for p in paths:
        out[kind_of(p, classes)].append(Path(p))
    return out
