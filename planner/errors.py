"""Errors a user can cause, each naming what is wrong, so the CLI and the server can report them.

The CLI turns any :class:`VantageError` into one line on stderr and exit code 2; the HTTP API turns it
into status 422. Nothing else should be raised at a user for bad input.
"""

from __future__ import annotations

from typing import Any


class VantageError(Exception):
    """Base of every error caused by the user's input."""


class WorldFileError(VantageError):
    """A world file (YAML world, ROS map YAML/PGM, HouseExpo JSON) that cannot be loaded.

    Attributes:
        path: the file, as the user named it.
        field: the offending field (dotted, e.g. ``furniture[2].height_m``), or '' for the whole file.
        problem: what is wrong, in words, including the value and what is allowed.
    """

    def __init__(self, path: str, field: str, problem: str) -> None:
        self.path = str(path)
        self.field = field
        self.problem = problem
        where = f"{self.path}: {field}: " if field else f"{self.path}: "
        super().__init__(where + problem)


class ParamError(VantageError, ValueError):
    """A parameter name that does not exist, or a value outside its allowed range."""

    def __init__(self, name: str, value: Any, problem: str) -> None:
        self.name = name
        self.value = value
        self.problem = problem
        super().__init__(f"parameter {name}={value!r}: {problem}")


class StartPoseError(VantageError, ValueError):
    """A start pose that is malformed or not on free space with clearance."""
