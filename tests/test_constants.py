"""One set of constants: the shared values are written once, in rbcsed.core.constants, the config schema's
defaults agree with them, and the unit conversion factors are written once, in rbcsed.core.units."""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

import yaml

from rbcsed.core import constants, units

SRC = Path(__file__).resolve().parents[1] / "src" / "rbcsed"
SCHEMA = Path(__file__).resolve().parents[1] / "workflow" / "schemas" / "config.schema.yaml"

SHARED = {
    310.0: "BODY_TEMPERATURE_K",
    0.42: "PAPER_GAMMA",
    0.86: "PAPER_PHIM",
    2.82: "RBC_EQUIVALENT_RADIUS_UM",
    1.2e-3: "PAPER_VISCOSITY_PA_S",
    3.91: "EVANS_FUNG_R0_UM",
    1020.5: "PLASMA_DENSITY_KG_PER_M3",
    0.0504: "SCENE_DT_US",
}
"""Values that must not appear as number literals in code outside rbcsed.core.constants (docstrings and comments
may quote them)."""


def _number_literals(path: Path):
    for tok in tokenize.generate_tokens(io.StringIO(path.read_text()).readline):
        if tok.type == tokenize.NUMBER:
            try:
                yield float(tok.string), tok.start[0]
            except ValueError:  # complex or other
                continue


def test_shared_values_are_written_only_in_constants():
    found = []
    for path in SRC.rglob("*.py"):
        if path.name == "constants.py" and path.parent.name == "core":
            continue
        for value, line in _number_literals(path):
            if value in SHARED:
                found.append(f"{path.relative_to(SRC)}:{line}: {value} (use constants.{SHARED[value]})")
    assert not found, "\n".join(found)


CONVERSION_FACTORS = {1e3, 1e6, 1e9, 1e12, 1e15, 1e-3, 1e-6, 1e-9, 1e-12, 1e-15, 60.0, 3600.0}
"""Powers of ten of the SI prefixes and the seconds of a minute and an hour: as a factor (a number literal right
after ``*`` / ``/`` or right before ``*`` / ``/``) they are unit conversions, to be written as the named constants of
rbcsed.core.units (``x_m * units.M_TO_MM``, ``t_s / units.S_PER_HOUR``)."""

FACTOR_OPERATORS = {"*", "/", "*=", "/="}

NOT_CONVERSIONS = {
    ("models/esr_fit.py", "1e-9 * h0)"): "floor of the t0 start threshold, relative to h0 (a tolerance)",
    ("models/esr_fit.py", "phi0 + 1e-9 * (1.0 - phi0)"): "phim's lower bound just above phi0 (a tolerance)",
    ("pipeline/scene/timescales.py", "xtol=1e-9 * hi"): "root finder tolerance relative to the bracket",
    ("validation/sphere_arrays.py", "1e-6 * r"): "overlap push margin relative to the radius (a tolerance)",
}
"""Factors of the list above that are no unit conversion, by file and a piece of their source line (robust to the
line moving), with the reason."""


def _factor_literals(path: Path):
    """(value, line number, source line) of each number literal in CONVERSION_FACTORS used as a factor."""
    skip = {tokenize.NL, tokenize.NEWLINE, tokenize.COMMENT, tokenize.INDENT, tokenize.DEDENT}
    toks = [t for t in tokenize.generate_tokens(io.StringIO(path.read_text()).readline) if t.type not in skip]
    for i, tok in enumerate(toks):
        if tok.type != tokenize.NUMBER:
            continue
        try:
            value = float(tok.string)
        except ValueError:  # complex
            continue
        before = toks[i - 1].string if i > 0 else ""
        after = toks[i + 1].string if i + 1 < len(toks) else ""
        if value in CONVERSION_FACTORS and (before in FACTOR_OPERATORS or after in FACTOR_OPERATORS):
            yield value, tok.start[0], tok.line


def test_unit_conversions_are_written_only_in_units():
    found, allowed = [], set()
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        if rel in ("core/units.py", "core/constants.py"):
            continue
        for value, line, text in _factor_literals(path):
            key = next((k for k in NOT_CONVERSIONS if k[0] == rel and k[1] in text), None)
            if key is None:
                found.append(f"{rel}:{line}: factor {value:g} (a named conversion of rbcsed.core.units?): "
                             f"{text.strip()}")
            else:
                allowed.add(key)
    assert not found, "\n".join(found)
    assert allowed == set(NOT_CONVERSIONS), f"stale NOT_CONVERSIONS entries: {set(NOT_CONVERSIONS) - allowed}"


def test_factor_check_sees_an_inline_conversion(tmp_path):
    src = tmp_path / "report.py"
    src.write_text('row = {"dh_mm": dh_m * 1e3, "t_h": t / 3600.0, "ms": 1e3 * dt, "eps": abs(x) < 1e-12}\n')
    assert [(v, line) for v, line, _ in _factor_literals(src)] == [(1e3, 1), (3600.0, 1), (1e3, 1)]


def test_named_conversions_hold_their_values():
    assert (units.M_TO_MM, units.MM_TO_M, units.UM_TO_M, units.UM2_TO_M2) == (1e3, 1e-3, 1e-6, 1e-12)
    assert (units.PER_UM2_TO_PER_M2, units.MILLIPA_S_TO_PA_S, units.PA_S_TO_MILLIPA_S) == (1e12, 1e-3, 1e3)
    assert (units.S_TO_MS, units.S_PER_MIN, units.S_PER_HOUR, units.LUPS_PER_MLUPS) == (1e3, 60.0, 3600.0, 1e6)
    assert units.M_PER_S2_TO_MICRO_ACCELERATION == units.M_TO_UM / units.S_TO_US**2


def test_constants_hold_the_shared_values():
    for value, name in SHARED.items():
        assert getattr(constants, name) == value


def test_config_schema_defaults_are_the_constants():
    schema = yaml.safe_load(SCHEMA.read_text())
    collapse = schema["properties"]["collapse"]["properties"]
    assert collapse["phim"]["default"] == constants.PAPER_PHIM
    assert collapse["gamma"]["default"] == constants.PAPER_GAMMA
    assert collapse["drho_kg_per_m3"]["default"] == constants.PAPER_DRHO_KG_PER_M3
    assert collapse["viscosity_Pa_s"]["default"] == constants.PAPER_VISCOSITY_PA_S
    assert collapse["g_m_per_s2"]["default"] == constants.PAPER_G_M_PER_S2
    assert collapse["h0_m"]["default"] == constants.PAPER_H0_M
    assert collapse["r_rbc_m"]["default"] == constants.PAPER_R_RBC_M


# --- physical arguments are required -------------------------------------------------------------------------------
PHYSICAL_SUFFIX = re.compile(
    r"_(um|um2|um3|us|ms|s|h|K|Pa|Pa_s|mPa_s|kBT|pg|m|mm|nm|kg|N|pN|J|m2|deg_C)$|_per_[A-Za-z0-9_]+$|_kg_per_m3$")
"""A parameter name that ends in a physical unit (``_um``, ``_us``, ``_Pa_s``, ``_kg_per_m3``, ``..._per_...``)."""

PHYSICAL_DIMENSIONLESS = {"phi", "phi0", "phim", "gamma", "m", "kozeny_constant", "gravity_amplification",
                          "reynolds", "epsilon"}
"""Dimensionless physical or model quantities (the WLC-POW exponent m, the Kozeny constant, ...)."""

NOT_PHYSICAL = {
    "timeout_s": "a wall-clock limit of a subprocess",
    "grace_s": "a wall-clock grace period of a stopping process",
    "equilibration_wall_s": "wall-clock time, the cost side of the error-against-run-time analysis",
    "elevation_deg": "the camera of a picture",
    "azimuth_deg": "the camera of a picture",
    "angles_rad": "the sampling grid of an orientation scan",
}
"""Unit-suffixed names that are not physical inputs (the reason is the value)."""


def _defaults(fn: ast.FunctionDef | ast.AsyncFunctionDef):
    a = fn.args
    positional = a.posonlyargs + a.args
    yield from zip(positional[len(positional) - len(a.defaults):], a.defaults)
    yield from ((arg, d) for arg, d in zip(a.kwonlyargs, a.kw_defaults) if d is not None)


def test_physical_arguments_have_no_hidden_defaults():
    """Outside the CLI (the boundary, whose options default to the config and these constants) a function takes
    its physical arguments as required parameters: a default other than None (None = derived from the others) is
    a hidden physical choice. Numerical knobs (tolerances, confidence levels, run lengths in relaxation times)
    may keep theirs."""
    found = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC)
        if rel.parts[0] == "cli":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for arg, default in _defaults(node):
                name = arg.arg
                if isinstance(default, ast.Constant) and default.value is None:
                    continue
                if name in NOT_PHYSICAL:
                    continue
                if PHYSICAL_SUFFIX.search(name) or name in PHYSICAL_DIMENSIONLESS:
                    found.append(f"{rel}:{node.lineno} {node.name}({name}={ast.unparse(default)})")
    assert not found, "physical arguments with a default:\n" + "\n".join(found)
