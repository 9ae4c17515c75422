"""Host code is what a lab runs against real boards: it may import only the standard library,
pyserial, numpy and scipy (and itself), never the emulator (`bus`, `firmware_sim`, `plants`), and it
never sleeps (control loops pace themselves on the board's reports). DESIGN.md, "Layers"."""

import ast
import sys
from pathlib import Path

import pytest

HOST = Path(__file__).resolve().parents[2] / "host"
FORBIDDEN = {"bus", "firmware_sim", "plants"}
ALLOWED_THIRD_PARTY = {"serial", "numpy", "scipy", "host"}
STDLIB = set(sys.stdlib_module_names) | {"__future__"}


def problems(source: str, name: str = "<src>", depth: int = 1) -> list[str]:
    """Every forbidden import or sleep in `source` (a module `depth` packages deep)."""
    tree = ast.parse(source, filename=name)
    found: list[str] = []

    def check_module(mod: str, line: int) -> None:
        top = mod.split(".")[0]
        if top in FORBIDDEN:
            found.append(f"{name}:{line}: imports the emulator ({mod})")
        elif top not in STDLIB and top not in ALLOWED_THIRD_PARTY:
            found.append(f"{name}:{line}: imports {mod}, which is neither stdlib nor pyserial/numpy/scipy")

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                check_module(alias.name, node.lineno)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                if node.level > depth:
                    found.append(f"{name}:{node.lineno}: relative import leaves the host package")
                continue
            check_module(node.module or "", node.lineno)
            if node.module == "time" and any(a.name == "sleep" for a in node.names):
                found.append(f"{name}:{node.lineno}: imports time.sleep")
        elif isinstance(node, ast.Call):
            fn = node.func
            dotted = ast.unparse(fn)
            if dotted in ("importlib.import_module", "import_module", "__import__") and node.args \
                    and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
                check_module(node.args[0].value, node.lineno)
            if dotted == "time.sleep" or dotted.endswith(".sleep") and dotted.split(".")[0] == "time":
                found.append(f"{name}:{node.lineno}: calls time.sleep")
    return found


def host_files() -> list[Path]:
    files = sorted(HOST.rglob("*.py"))
    assert files, f"no host sources under {HOST}"
    return files


@pytest.mark.parametrize("path", host_files(), ids=lambda p: str(p.relative_to(HOST)))
def test_host_module_imports(path):
    depth = len(path.relative_to(HOST).parts)
    assert problems(path.read_text(encoding="utf-8"), str(path), depth) == []


@pytest.mark.parametrize("source", [
    "import bus",
    "import bus.urlhandler.protocol_softloop",
    "from firmware_sim import rig",
    "from plants.mckibben import McKibben",
    "import importlib\nimportlib.import_module('bus.urlhandler')",
    "__import__('plants')",
    "import pandas",
    "import time\ntime.sleep(0.1)",
    "from time import sleep",
    "from .. import bus",
])
def test_the_checker_catches(source):
    assert problems(source) != []


@pytest.mark.parametrize("source", [
    "import serial\nimport numpy as np\nfrom scipy import signal\nimport json, time\nt = time.monotonic()",
    "from host.firmata import Firmata",
    "from . import units",
    # the URL handler package is registered by name, as a string: that is not an import
    "import serial\nserial.protocol_handler_packages.append('bus.urlhandler')",
])
def test_the_checker_allows(source):
    assert problems(source) == []


def test_importing_host_does_not_load_the_emulator():
    import subprocess
    code = ("import sys, host, host.cli, host.protocols, host.transport; "
            "host.transport.register_softloop_handler(); "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('bus', 'firmware_sim', 'plants')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    p = subprocess.run([sys.executable, "-c", code], cwd=HOST.parent, capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 0, p.stdout + p.stderr
