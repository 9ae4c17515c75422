"""The JSON documents the CLI writes and reads back (calibrations): read with one-line errors that
name the file, written whole or not at all."""

from __future__ import annotations

import json
import os
import tempfile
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


def write_json(path: str | Path, doc: Any) -> None:
    """`doc` as indented JSON at `path`, whole or not at all: written to a temporary file beside it
    and renamed over it, so a failure part way (a full disk) leaves an existing file as it was (a
    `skin learn --out` over its own `--calibration` must not lose it). ValueError("cannot write PATH:
    …") on failure. The file gets the mode an ordinary write would give it."""
    target = os.path.realpath(path)
    text = json.dumps(doc, indent=2) + "\n"
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(target)}.", suffix=".tmp",
                                   dir=os.path.dirname(target))
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        if os.path.exists(target):
            mode = os.stat(target).st_mode & 0o7777
        else:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(tmp, mode)
        os.replace(tmp, target)
        tmp = None
    except OSError as exc:
        raise ValueError(f"cannot write {path}: {exc.strerror or exc}") from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
