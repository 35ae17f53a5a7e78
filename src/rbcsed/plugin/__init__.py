"""The rbcsed LAMMPS plugin (C++ sources in this folder, compiled by ``make setup`` into build/rbcsedplugin.so).

Library code never builds it: :func:`ensure_plugin` returns the compiled plugin's path, or raises
:class:`PluginNotBuilt` saying how to build it, when it is missing or older than its sources.
"""

from __future__ import annotations

from pathlib import Path

from rbcsed.core.errors import NotSetUp
from rbcsed.lammps.env import plugin_path

SOURCE_DIR = Path(__file__).resolve().parent


class PluginNotBuilt(NotSetUp):
    """The compiled plugin is missing or older than its C++ sources."""


def is_stale() -> bool:
    """Whether the compiled plugin is missing or older than one of its sources.

    Returns
    -------
    bool
        True if :func:`rbcsed.lammps.env.plugin_path` does not exist or is older than a ``.cpp``/``.h`` here.
    """
    so = plugin_path()
    if not so.exists():
        return True
    newest = max(p.stat().st_mtime for p in SOURCE_DIR.iterdir() if p.suffix in (".cpp", ".h"))
    return so.stat().st_mtime < newest


def ensure_plugin() -> Path:
    """The compiled plugin's path, checked to be present and current.

    Returns
    -------
    Path
        The shared library LAMMPS loads with ``plugin load``.

    Raises
    ------
    PluginNotBuilt
        The plugin is missing or older than its sources; the message says how to build it (``make setup`` in the
        checkout, or ``RBCSED_PLUGIN`` pointing at a build).
    """
    so = plugin_path()
    if is_stale():
        state = "missing" if not so.exists() else "older than its sources in " + str(SOURCE_DIR)
        raise PluginNotBuilt(
            f"the rbcsed LAMMPS plugin {so} is {state}: run `make setup` in the rbcsed checkout "
            "(or set RBCSED_PLUGIN to a current build)"
        )
    return so
