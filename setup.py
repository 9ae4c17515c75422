"""Build hook: compiles the emulator's hot modules with mypyc where a C compiler is present.

The modules stay ordinary Python; compiled, they run the same code 2-3x faster (README, "Speed").
`SOFTLOOP_PURE=1 pip install -e .` skips the compilation; without a compiler the build falls back
to the pure modules on its own. Which modules, and how an edited one is kept from running stale,
is in `softloop_native.py`.
"""

import json
import os
import runpy
from pathlib import Path

from setuptools import setup

ROOT = Path(__file__).resolve().parent
native = runpy.run_path(str(ROOT / "softloop_native.py"))


def ext_modules() -> list:
    if os.environ.get("SOFTLOOP_PURE"):
        return []
    try:
        from mypyc.build import mypycify
    except ImportError:         # a build without mypyc (an offline mirror): the pure modules
        return []
    sources = native["COMPILED"]
    native["STAMP"].write_text(json.dumps({p: native["digest"](ROOT / p) for p in sources}, indent=1))
    extensions = mypycify(["--ignore-missing-imports", *sources], opt_level="3")
    for ext in extensions:
        ext.optional = True     # no C compiler: install the pure modules rather than fail
    return extensions


setup(ext_modules=ext_modules())
