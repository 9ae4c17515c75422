"""Build hook: compiles the emulator's hot modules with mypyc where a C compiler is present.

The modules stay ordinary Python. Compiled, they run the same code 1.5-4 times faster (README,
"The compiled build"). `SOFTLOOP_PURE=1 pip install -e .` installs without compiling. Without a C
compiler, the build falls back to the pure modules by itself. Which modules, and how an edited
one is kept from running stale, is in `softloop_native.py`.

Every build first removes every library an earlier build left, in the tree and in build/. The
stamp is written only after the compiler has succeeded, only when every module and the shared
library were built, and only if no source changed while they compiled. So a failed, partial or
raced build can't leave libraries that look current.
"""

import json
import runpy
from pathlib import Path

from setuptools import setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent
native = runpy.run_path(str(ROOT / "softloop_native.py"))
#: the sources as mypyc read them (set by `ext_modules`): a source edited during the long
#: compile must not be stamped as compiled
DIGESTS: dict[str, str] = {}


def remove_libraries(root: Path) -> None:
    """Every library of an earlier build under `root`, and its stamp."""
    for lib in native["built_libraries"](root):
        lib.unlink()
    native["stamp_path"](root).unlink(missing_ok=True)


class BuildExt(build_ext):
    """build_ext, then the stamp: {"group": shared library, "sources": {path: SHA-256}}."""

    def run(self) -> None:
        if self.inplace:
            remove_libraries(ROOT)
        remove_libraries(Path(self.build_lib))   # else a module that fails is copied in from there
        super().run()
        built = {ext.name: Path(self.get_ext_fullpath(ext.name)) for ext in self.extensions}
        if not all(path.exists() for path in built.values()):
            return                     # a module failed (no compiler): the sources will run
        if any(native["digest"](ROOT / p) != d for p, d in DIGESTS.items()):
            return                     # edited while compiling: no stamp, so the sources run
        group = next(path.name for name, path in built.items() if name.endswith("__mypyc"))
        out = native["stamp_path"](ROOT if self.inplace else Path(self.build_lib))
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"group": group, "sources": DIGESTS}, indent=1))


def ext_modules() -> list:
    if native["pure_requested"]():
        remove_libraries(ROOT)  # what an earlier build compiled would run again once it is unset
        return []
    try:
        from mypyc.build import mypycify
    except ImportError:         # a build without mypyc (--no-build-isolation): the pure modules
        return []
    DIGESTS.update({p: native["digest"](ROOT / p) for p in native["COMPILED"]})
    extensions = mypycify(["--ignore-missing-imports", *native["COMPILED"]], opt_level="3")
    for ext in extensions:
        ext.optional = True     # no C compiler: install the pure modules rather than fail
    return extensions


setup(ext_modules=ext_modules(), cmdclass={"build_ext": BuildExt})
