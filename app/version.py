"""poolbot's version: the installed distribution's, or the checkout's ``pyproject.toml``."""

from __future__ import annotations

from importlib import metadata
from pathlib import Path


def version() -> str:
    """The version string, e.g. ``0.1.0`` (``unknown`` when neither source has one)."""
    try:
        return metadata.version("poolbot")
    except metadata.PackageNotFoundError:
        import tomllib

        pyproject = Path(__file__).resolve().parents[1] / "pyproject.toml"
        try:
            return tomllib.loads(pyproject.read_text())["project"]["version"]
        except (OSError, KeyError, tomllib.TOMLDecodeError):
            return "unknown"
