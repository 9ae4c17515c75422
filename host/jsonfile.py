"""The JSON documents the CLI writes and reads back (calibrations): read with one-line errors that
name the file, written whole or not at all."""

from __future__ import annotations

import json
import os
import stat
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


def check_writable_whole(path: str | Path) -> None:
    """Refuse, before a run, a `path` that :func:`write_json` could not replace: its directory missing
    or read-only (the document is written beside it, then renamed over it), or something other than
    a regular file there (a device, a FIFO). ValueError("cannot write PATH: …")."""
    target = os.path.realpath(path)
    where = os.path.dirname(target)
    if not os.path.isdir(where):
        raise ValueError(f"cannot write {path}: no such directory")
    if os.path.isdir(target):
        raise ValueError(f"cannot write {path}: it is a directory")
    if os.path.exists(target) and not stat.S_ISREG(os.stat(target).st_mode):
        raise ValueError(f"cannot write {path}: not a regular file")
    if not os.access(where, os.W_OK):
        raise ValueError(f"cannot write {path}: its directory is read-only (the file is written beside it, "
                         f"then renamed)")


def write_json(path: str | Path, doc: Any) -> None:
    """`doc` as indented JSON at `path`, whole or not at all: written and synced to a temporary file
    beside it, then renamed over it, so a failure part way (a full disk, a power cut) leaves an
    existing file as it was (a `skin learn --out` over its own `--calibration` must not lose it).
    ValueError("cannot write PATH: …") on failure. A new file gets the mode an ordinary write would
    (the umask applies), a rewritten one keeps its mode."""
    check_writable_whole(path)
    target = os.path.realpath(path)
    text = json.dumps(doc, indent=2) + "\n"
    tmp = None
    try:
        for attempt in range(100):
            name = os.path.join(os.path.dirname(target),
                                f".{os.path.basename(target)}.{os.getpid()}.{attempt}.tmp")
            try:
                fd = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            except FileExistsError:
                continue
            tmp = name
            break
        else:
            raise ValueError(f"cannot write {path}: no free temporary name beside it")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        if os.path.exists(target):
            os.chmod(tmp, os.stat(target).st_mode & 0o7777)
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
