"""Render LAMMPS input scripts from the Jinja2 templates in ``lammps_inputs/`` (package data of ``rbcsed``).

Convention: one template block per physical component under ``lammps_inputs/blocks/<component>.lmp.j2``; whole
inputs (scenes, validation runs) under ``lammps_inputs/<name>.lmp.j2`` include the blocks they need. Undefined
template variables are errors (StrictUndefined), so a forgotten parameter never renders as an empty string.
"""

from __future__ import annotations

import functools
from pathlib import Path

import jinja2

TEMPLATE_PACKAGE, TEMPLATE_FOLDER = "rbcsed", "lammps_inputs"
"""The templates ship inside the package (``src/rbcsed/lammps_inputs/``), found through importlib, so rendering
works from an installed package as well as from the checkout."""


@functools.cache
def environment() -> jinja2.Environment:
    """The Jinja2 environment of the LAMMPS templates (strict: an undefined variable is an error).

    Returns
    -------
    jinja2.Environment
        Loads templates from the package data folder ``rbcsed/lammps_inputs``.
    """
    return jinja2.Environment(
        loader=jinja2.PackageLoader(TEMPLATE_PACKAGE, TEMPLATE_FOLDER),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )


def render(template: str, **params) -> str:
    """Render ``lammps_inputs/<template>`` with ``params``; floats print with full precision (repr).

    Parameters
    ----------
    template : str
        Path of the template relative to ``lammps_inputs/``, e.g. ``"scene.lmp.j2"``.
    **params
        The template's variables; a missing one raises.

    Returns
    -------
    str
        The rendered LAMMPS input.

    Raises
    ------
    jinja2.TemplateNotFound
        No such template.
    jinja2.UndefinedError
        The template uses a variable not in ``params``.
    """
    return environment().get_template(template).render(**params)


def write_input(path: str | Path, template: str, **params) -> Path:
    """Render ``template`` to ``path`` atomically (written to a temporary name, then renamed).

    Parameters
    ----------
    path : str or Path
        The input script to write; its folder is created.
    template : str
        As in :func:`render`.
    **params
        As in :func:`render`.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(render(template, **params))
    tmp.replace(path)
    return path
