"""One set of constants: the shared values are written once, in rbcsed.core.constants, and the config schema's
defaults agree with them."""

from __future__ import annotations

import io
import tokenize
from pathlib import Path

import yaml

from rbcsed.core import constants

SRC = Path(__file__).resolve().parents[1] / "src" / "rbcsed"
SCHEMA = Path(__file__).resolve().parents[1] / "workflow" / "schemas" / "config.schema.yaml"

SHARED = {
    310.0: "BODY_TEMPERATURE_K",
    0.42: "PAPER_GAMMA",
    0.86: "PAPER_PHIM",
    2.82: "RBC_EQUIVALENT_RADIUS_UM",
    1.2e-3: "PAPER_ETA_PA_S",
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


def test_constants_hold_the_shared_values():
    for value, name in SHARED.items():
        assert getattr(constants, name) == value


def test_config_schema_defaults_are_the_constants():
    schema = yaml.safe_load(SCHEMA.read_text())
    collapse = schema["properties"]["collapse"]["properties"]
    assert collapse["phim"]["default"] == constants.PAPER_PHIM
    assert collapse["gamma"]["default"] == constants.PAPER_GAMMA
    assert collapse["drho_kg_per_m3"]["default"] == constants.PAPER_DRHO_KG_PER_M3
    assert collapse["eta_Pa_s"]["default"] == constants.PAPER_ETA_PA_S
    assert collapse["g_m_per_s2"]["default"] == constants.PAPER_G_M_PER_S2
    assert collapse["h0_m"]["default"] == constants.PAPER_H0_M
    assert collapse["r_rbc_m"]["default"] == constants.PAPER_R_RBC_M
