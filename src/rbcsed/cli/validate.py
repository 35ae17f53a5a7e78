"""``rbcsed validate ...``: validation runs against published results.

Each validation registers itself from its own module (``VALIDATION_MODULES``) with ``register(subparsers)``.
"""

from __future__ import annotations

import importlib

VALIDATION_MODULES = [
    # e.g. "validate_stretch" (RBC optical tweezers), "validate_poiseuille" (fluid viscosity)
    "validate_stretch",
    "validate_poiseuille",
    "validate_sphere_array",
]


def register(subparsers) -> None:
    p = subparsers.add_parser("validate", help="validation runs against published results")
    sub = p.add_subparsers(dest="validation", metavar="VALIDATION")
    for name in VALIDATION_MODULES:
        importlib.import_module(f"rbcsed.cli.{name}").register(sub)
