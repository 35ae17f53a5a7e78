"""The workflow configuration: load the YAML, apply the preset, fill defaults, validate.

Resolution order (later wins)::

    schema defaults  <  presets[preset]  <  keys set at the top level of config/config.yaml or with --config

``config/config.yaml`` holds ``preset:`` (which bundle to use: ``demo``, ``paper``, ``tiny``), ``presets:`` (the
bundles) and any user keys. The merged configuration is checked against ``workflow/schemas/config.schema.yaml``
with jsonschema; the first violation becomes a :class:`rbcsed.core.errors.ParameterError` that names the key path,
the value and the allowed range (``config key sweep.phi[2] = 0.8 is not allowed: must be <= 0.55``), so that an
invalid config stops before any job. When the simulation branch is on, every sweep point is also built once with
:func:`rbcsed.pipeline.scene.spec.from_workflow_config`, so a scene setting out of range stops the workflow at load
time too.

Snakemake's own ``validate()`` would do the schema part, but its messages print the whole schema; this module is
what the Snakefile calls (``workflow/rules/common.smk``) and what ``rbcsed config check`` uses.
"""

from __future__ import annotations

import copy
import itertools
from pathlib import Path
from typing import Any

import jsonschema

from rbcsed.core.errors import ParameterError
from rbcsed.core.inputs import schema_reason

REPO_ROOT = Path(__file__).resolve().parents[3]
DEFAULT_SCHEMA_PATH = REPO_ROOT / "workflow" / "schemas" / "config.schema.yaml"
DEFAULT_CONFIG_PATH = REPO_ROOT / "config" / "config.yaml"
DEFAULT_PRESET = "demo"


# --- reading and merging ---------------------------------------------------------------------------------------
def load_yaml(path: str | Path) -> dict:
    """Read a YAML mapping (:func:`rbcsed.core.inputs.read_yaml`).

    A missing, empty or unreadable file, a syntax error or a non-mapping is a ParameterError naming the file; an empty
    document (only comments or blank lines) is ``{}``.

    Parameters
    ----------
    path : str or pathlib.Path
        The YAML (or JSON) file.

    Returns
    -------
    dict
        The mapping (``{}`` for an empty document).

    Raises
    ------
    ParameterError
        (:class:`rbcsed.core.inputs.InputError`) the file is missing, empty, unreadable, not valid YAML or not a
        mapping.
    """
    from rbcsed.core.inputs import InputError, read_yaml

    try:
        return read_yaml(path, "config file")
    except InputError as exc:
        if exc.reason.endswith("holds no document (only comments or blank lines)"):
            return {}
        raise


def deep_merge(base: dict, over: dict) -> dict:
    """A new dict: ``base`` with ``over`` merged in; nested mappings merge, anything else (lists too) is replaced.

    Both inputs are left unchanged (values are deep-copied).

    Parameters
    ----------
    base : dict
        The mapping merged into.
    over : dict
        The mapping whose values win (None: nothing merged).

    Returns
    -------
    dict
        The merged mapping.
    """
    out = copy.deepcopy(base)
    for key, value in (over or {}).items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def apply_preset(raw: dict) -> dict:
    """Merge ``raw["presets"][raw["preset"]]`` under the user's top-level keys; drop ``presets``.

    Parameters
    ----------
    raw : dict
        The configuration as read; ``preset`` defaults to :data:`DEFAULT_PRESET` (``demo``).

    Returns
    -------
    dict
        The preset's bundle with the user's keys merged over it, ``preset`` set to the name used, no ``presets``.

    Raises
    ------
    ParameterError
        ``presets`` is not a mapping, the preset is not one of its names, or its bundle is not a mapping.
    """
    raw = dict(raw)
    presets = raw.pop("presets", None) or {}
    name = raw.pop("preset", DEFAULT_PRESET)
    if not isinstance(presets, dict):
        raise ParameterError("config key presets", type(presets).__name__, "must be a mapping name -> settings")
    if name not in presets:
        allowed = ", ".join(sorted(presets)) or "(no presets defined)"
        raise ParameterError("config key preset", name, f"must be one of {allowed}")
    bundle = presets[name] or {}
    if not isinstance(bundle, dict):
        raise ParameterError(f"config key presets.{name}", type(bundle).__name__, "must be a mapping")
    merged = deep_merge(bundle, raw)
    merged["preset"] = name
    return merged


# --- schema: defaults and validation ---------------------------------------------------------------------------
def fill_defaults(instance: Any, schema: dict) -> Any:
    """Insert the schema's ``default`` of every missing property, recursively (objects and arrays of objects).

    Parameters
    ----------
    instance : Any
        The configuration (or a part of it); mappings are filled in place.
    schema : dict
        The JSON schema (or the sub-schema) of ``instance``.

    Returns
    -------
    Any
        ``instance`` with the defaults filled in (a new list for arrays).
    """
    if isinstance(instance, dict) and "properties" in schema:
        for key, sub in schema["properties"].items():
            if key not in instance and "default" in sub:
                instance[key] = copy.deepcopy(sub["default"])
            if key in instance:
                instance[key] = fill_defaults(instance[key], sub)
    elif isinstance(instance, list) and isinstance(schema.get("items"), dict):
        instance = [fill_defaults(item, schema["items"]) for item in instance]
    return instance


_TRUE, _FALSE = {"true", "yes", "on", "1"}, {"false", "no", "off", "0"}


def coerce_strings(instance: Any, schema: dict) -> Any:
    """Turn strings into the numbers/booleans the schema asks for, recursively.

    ``snakemake --config`` passes ``simulate=true`` as the string "true" and nested YAML (``sweep='{phi: [0.2]}'``)
    with every scalar a string; this makes those values what the user meant. Anything unparsable is left as it is,
    for the schema check to report. In an object without ``properties`` (a free section such as ``scene``) each
    scalar's type is guessed.

    Parameters
    ----------
    instance : Any
        The configuration (or a part of it).
    schema : dict
        The JSON schema (or the sub-schema) of ``instance``.

    Returns
    -------
    Any
        The coerced value (new mappings and lists; ``instance`` is not modified).
    """
    types = schema.get("type")
    types = types if isinstance(types, list) else [types]
    if isinstance(instance, str):
        text = instance.strip()
        if "boolean" in types and text.lower() in _TRUE | _FALSE:
            return text.lower() in _TRUE
        if "integer" in types:
            try:
                return int(text)
            except ValueError:
                pass
        if "number" in types:
            try:
                return float(text)
            except ValueError:
                pass
        if "null" in types and text.lower() in ("null", "none", "~"):
            return None
        return instance
    if isinstance(instance, dict) and "properties" in schema:
        return {k: coerce_strings(v, schema["properties"].get(k, {})) for k, v in instance.items()}
    if isinstance(instance, dict) and "object" in types:  # a free section (scene): guess each scalar's type
        return {k: _coerce_free(v) for k, v in instance.items()}
    if isinstance(instance, list) and isinstance(schema.get("items"), dict):
        return [coerce_strings(item, schema["items"]) for item in instance]
    return instance


def _coerce_free(value: Any) -> Any:
    """A string that reads as an integer, a float, a boolean or null becomes one (for sections without schema)."""
    if isinstance(value, dict):
        return {k: _coerce_free(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_coerce_free(v) for v in value]
    if not isinstance(value, str):
        return value
    for parse in (int, float):
        try:
            return parse(value)
        except ValueError:
            pass
    low = value.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    return None if low in ("null", "~") else value


def _key_path(path) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def validate_against_schema(config: dict, schema: dict) -> None:
    """Raise ParameterError for the first schema violation (in key order), naming key path, value and range.

    Parameters
    ----------
    config : dict
        The configuration (presets applied, defaults filled).
    schema : dict
        The JSON schema (Draft 7).

    Raises
    ------
    ParameterError
        The first violation; an unknown key is named with the value ``(unknown key)``.
    """
    validator = jsonschema.Draft7Validator(schema)
    errors = sorted(validator.iter_errors(config), key=lambda e: [str(p) for p in e.absolute_path])
    if not errors:
        return
    err = errors[0]
    value = err.instance
    if err.validator == "additionalProperties" and isinstance(value, dict):
        unknown = sorted(set(value) - set(err.schema.get("properties", {})))
        name = _key_path(list(err.absolute_path) + [unknown[0]]) if unknown else _key_path(err.absolute_path)
        raise ParameterError(f"config key {name}", "(unknown key)", schema_reason(err))
    raise ParameterError(f"config key {_key_path(err.absolute_path)}", value, schema_reason(err))


# --- checks that span several keys -----------------------------------------------------------------------------
def _check_collapse(cfg: dict) -> None:
    col = cfg["collapse"]
    phim = col["phim"]
    curves = col["curves"]
    if len(curves["t0_s"]) != len(curves["phi0"]):
        raise ParameterError("config key collapse.curves.t0_s", curves["t0_s"],
                             f"must hold one delay time per phi0 ({len(curves['phi0'])} values)")
    for i, phi0 in enumerate(curves["phi0"]):
        if phi0 >= phim:
            raise ParameterError(f"config key collapse.curves.phi0[{i}]", phi0, f"must be < collapse.phim = {phim:g}")
    for i, phi0 in enumerate(cfg["esr_prediction"]["phi0"]):
        if phi0 >= phim:
            raise ParameterError(f"config key esr_prediction.phi0[{i}]", phi0, f"must be < collapse.phim = {phim:g}")
    mc = col["master_curve"]
    if not mc["phi_min"] < mc["phi_max"] < phim:
        raise ParameterError("config key collapse.master_curve.phi_max", mc["phi_max"],
                             f"must satisfy phi_min = {mc['phi_min']:g} < phi_max < collapse.phim = {phim:g}")


def _check_recordings(cfg: dict, base_dir: Path) -> None:
    """Each recording must be a CSV that ``rbcsed collapse fit`` accepts (read and checked as it would be)."""
    from rbcsed.models import esr_fit
    seen = set()
    for i, rec in enumerate(cfg["esr_recordings"]):
        if rec["name"] in seen:
            raise ParameterError(f"config key esr_recordings[{i}].name", rec["name"], "must be unique")
        seen.add(rec["name"])
        path = Path(rec["path"])
        full = path if path.is_absolute() else base_dir / path
        if not full.is_file():
            raise ParameterError(f"config key esr_recordings[{i}].path", rec["path"],
                                 f"must be an existing CSV file (relative to {base_dir})")
        try:
            for r in esr_fit.read_recordings(full, phi0=rec.get("phi0"), h0_m=rec.get("h0_m")):
                esr_fit.check_recording(r.t_s, r.h_m, phi0=r.phi0, h0_m=r.h0_m)
        except ParameterError as exc:
            raise ParameterError(f"config key esr_recordings[{i}].path", rec["path"],
                                 f"must be a recording that `rbcsed collapse fit` accepts: {exc}") from None


def sweep_points(cfg: dict) -> list[dict]:
    """Every simulation of the sweep: dicts with kind, phi, epsilon_kBT, seed (the Paramspace rows).

    The product kinds x phi x epsilon_kBT x seeds, then the ``controls`` (phi, epsilon_kBT) points for every kind and
    for the control's own ``seeds`` (default: the sweep's), each point once (one already in the product is not
    repeated).

    Parameters
    ----------
    cfg : dict
        A resolved configuration (its ``sweep`` section: ``kinds``, ``phi``, ``epsilon_kBT``, ``seeds``, optional
        ``controls``).

    Returns
    -------
    list of dict
        One ``{"kind", "phi", "epsilon_kBT", "seed"}`` per simulation, grouped by kind.

    Raises
    ------
    KeyError
        ``cfg`` lacks one of the sweep keys (it is not resolved).
    """
    sw = cfg["sweep"]
    seeds = [int(s) for s in sw["seeds"]]
    points = [(float(phi), float(eps), seed)
              for phi, eps, seed in itertools.product(sw["phi"], sw["epsilon_kBT"], seeds)]
    for control in sw.get("controls", []):
        for seed in control.get("seeds", seeds):
            point = (float(control["phi"]), float(control["epsilon_kBT"]), int(seed))
            if point not in points:
                points.append(point)
    return [{"kind": kind, "phi": phi, "epsilon_kBT": eps, "seed": seed}
            for kind, (phi, eps, seed) in itertools.product(sw["kinds"], points)]


def _check_scenes(cfg: dict) -> None:
    """Build every sweep point's scene spec once (cheap), so a bad scene setting stops before any job."""
    try:
        from rbcsed.pipeline.scene.spec import from_workflow_config
    except ImportError:  # the scene module is not installed (yet): nothing more to check here
        return
    for point in sweep_points(cfg):
        try:
            from_workflow_config(cfg["scene"], **point)
        except ParameterError as exc:
            where = ", ".join(f"{k}={v}" for k, v in point.items())
            raise ParameterError(f"config key scene.{exc.name} (scene {where})", exc.value, exc.allowed) from None


# --- the entry points ------------------------------------------------------------------------------------------
def resolve_config(raw: dict, *, schema_path: str | Path | None = None, base_dir: str | Path = ".",
                   check_scenes: bool = True) -> dict:
    """The validated configuration the workflow runs on: preset applied, defaults filled in, cross-checked.

    ``raw`` is what Snakemake read (config file merged with ``--config``); ``base_dir`` is where relative paths of
    ESR recordings are looked up (the working directory). Raises ParameterError on the first problem.

    Parameters
    ----------
    raw : dict
        The configuration as read.
    schema_path : str or pathlib.Path or None, optional
        The config schema; default None: :data:`DEFAULT_SCHEMA_PATH`.
    base_dir : str or pathlib.Path, optional
        Folder of relative ESR recording paths; default ``"."``.
    check_scenes : bool, optional
        With ``simulate`` on, build every sweep point's scene spec once; default True.

    Returns
    -------
    dict
        The resolved configuration.

    Raises
    ------
    ParameterError
        The schema cannot be read, the preset is unknown, a key violates the schema, the collapse settings are
        inconsistent (``t0_s`` per ``phi0``, ``phi0 < phim``, master-curve range), an ESR recording is missing,
        duplicated or refused by ``rbcsed collapse fit``, or a sweep point's scene spec is out of range.
    """
    schema = load_yaml(schema_path or DEFAULT_SCHEMA_PATH)
    cfg = apply_preset(raw)
    cfg = coerce_strings(cfg, schema)
    cfg = fill_defaults(cfg, schema)
    validate_against_schema(cfg, schema)
    _check_collapse(cfg)
    _check_recordings(cfg, Path(base_dir))
    if cfg["simulate"] and check_scenes:
        _check_scenes(cfg)
    return cfg


def load_config(path: str | Path = DEFAULT_CONFIG_PATH, overrides: dict | None = None, **kwargs) -> dict:
    """Read ``path``, merge ``overrides`` (as ``snakemake --config`` would) and resolve it.

    Parameters
    ----------
    path : str or pathlib.Path, optional
        The config file; default :data:`DEFAULT_CONFIG_PATH` (``config/config.yaml``).
    overrides : dict or None, optional
        Keys merged over the file's (:func:`deep_merge`); default None.
    **kwargs
        Passed to :func:`resolve_config` (``schema_path``, ``base_dir``, ``check_scenes``).

    Returns
    -------
    dict
        The resolved configuration.

    Raises
    ------
    ParameterError
        The file cannot be read as a mapping, or :func:`resolve_config` refuses the configuration.
    """
    raw = deep_merge(load_yaml(path), overrides or {})
    return resolve_config(raw, **kwargs)


__all__ = ["load_config", "resolve_config", "apply_preset", "deep_merge", "fill_defaults",
           "validate_against_schema", "sweep_points", "load_yaml", "DEFAULT_SCHEMA_PATH", "DEFAULT_CONFIG_PATH"]
