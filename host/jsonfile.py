"""The JSON documents the CLI writes and reads back (calibrations): read with one-line errors that
name the file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def read_json(path: str | Path, what: str) -> Any:
    """The parsed document at `path`; ValueError("cannot read WHAT PATH: …" / "PATH: not JSON …")."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not JSON (not UTF-8 text: byte 0x{exc.object[exc.start]:02X} at offset "
                         f"{exc.start})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not JSON ({exc.msg}, line {exc.lineno})") from None
