"""Result documents written whole or not at all (host/jsonfile.py): a write that fails part way, here
a file-size limit standing in for a full disk, leaves the existing file as it was."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from host.jsonfile import check_writable_whole, read_json, write_json

ROOT = Path(__file__).resolve().parents[2]


def test_write_then_read_back_with_an_ordinary_files_mode(tmp_path):
    path = tmp_path / "cal.json"
    write_json(path, {"a": [1, 2.5, None]})
    assert read_json(path, "calibration") == {"a": [1, 2.5, None]}
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask
    path.chmod(0o640)
    write_json(path, {"b": 1})                          # a rewrite keeps the file's mode
    assert path.stat().st_mode & 0o777 == 0o640 and json.loads(path.read_text()) == {"b": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cal.json"]     # no temporary left


def test_a_write_that_fails_part_way_leaves_the_old_file(tmp_path):
    path = tmp_path / "cal.json"
    write_json(path, {"old": True})
    before = path.read_bytes()
    # a child whose files may not grow past 64 bytes (SIGXFSZ ignored: the write fails with EFBIG)
    code = ("import resource, signal, sys\n"
            "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
            "resource.setrlimit(resource.RLIMIT_FSIZE, (64, 64))\n"
            "from host.jsonfile import write_json\n"
            "try:\n"
            f"    write_json({str(path)!r}, {{'new': 'x' * 1000}})\n"
            "except ValueError as exc:\n"
            "    print(exc)\n"
            "    sys.exit(3)\n")
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert run.returncode == 3, run.stderr
    assert run.stdout.startswith(f"cannot write {path}: ") and run.stdout.count("\n") == 1, run.stdout
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cal.json"]


def test_what_cannot_be_replaced_is_refused_in_one_line(tmp_path):
    with pytest.raises(ValueError, match=r"^cannot write .*/nodir/c\.json: no such directory$"):
        check_writable_whole(tmp_path / "nodir" / "c.json")
    with pytest.raises(ValueError, match=r"^cannot write .*: it is a directory$"):
        check_writable_whole(tmp_path)
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match=r"^cannot write .*/pipe: not a regular file$"):
        write_json(fifo, {})
    assert fifo.is_fifo()                               # not replaced by a regular file


def test_a_symlinked_file_is_rewritten_where_it_points(tmp_path):
    real = tmp_path / "real.json"
    write_json(real, {"v": 1})
    link = tmp_path / "cal.json"
    link.symlink_to(real)
    write_json(link, {"v": 2})
    assert link.is_symlink() and json.loads(real.read_text()) == {"v": 2}
