"""Helpers the command modules share: a JSON option read with a one-line error, and the wrapper that turns a
malformed workflow file into one line naming the key and the files."""

from __future__ import annotations

import json

from rbcsed.core.errors import ParameterError


def json_arg(name: str, text: str):
    """A command-line option holding a JSON document, parsed.

    Parameters
    ----------
    name : str
        The option's name, for the message (e.g. ``"--collapse"``).
    text : str
        Its value.

    Returns
    -------
    Any
        The parsed document.

    Raises
    ------
    ParameterError
        ``text`` is not JSON.
    """
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ParameterError(name, text[:60], f"must be a JSON document ({exc})") from None


def _one_line(exc) -> str:
    return " ".join(str(exc).split())


def checked(func, command: str = "report"):
    """``func`` (a command handler) with a malformed input reported as one line instead of a traceback.

    The workflow writes these files; a hand-made or foreign one that lacks a key or holds the wrong kind of document
    gets a :class:`ParameterError` naming the key and the inputs.

    Parameters
    ----------
    func : callable
        The handler, ``func(args) -> int``.
    command : str
        The command as the user typed it after ``rbcsed`` (``"report"`` adds the report sub-command).

    Returns
    -------
    callable
        The wrapped handler.
    """

    def run(args) -> int:
        try:
            return func(args)
        except (KeyError, IndexError, TypeError, AttributeError) as exc:
            files = [str(x) for x in (getattr(args, "inputs", None) or [getattr(args, "table", None)]) if x]
            what = f"key {exc.args[0]!r} is missing" if isinstance(exc, KeyError) else _one_line(exc)
            if not files:  # master-curve: the parameters come as --collapse JSON
                raise ParameterError("--collapse", getattr(args, "collapse", None),
                                     f"must be the collapse-model parameters of the config ({what})") from None
            label = f"report {args.report_command}" if command == "report" else command
            raise ParameterError(f"inputs of `rbcsed {label}`", ", ".join(files)[:200],
                                 f"must be files the workflow wrote ({what})") from None

    return run
