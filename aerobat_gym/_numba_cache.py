"""numba's on-disk cache, keyed to every source file that holds compiled code, and a note on
stderr while the kernels compile.

numba's ``cache=True`` stamps a cached function with its *own* file only. A caller that
inlines (or links) a compiled callee from another module keeps its cached machine code when
that callee's file changes: editing ``aero.py`` once left ``integrate`` running the old
aerodynamics from the cache. This module installs a cache locator, for this package's files
only, whose source stamp is one hash over ``params.py`` and every module of the package that
uses numba, and whose cache folder is named by that hash. Any edit of any kernel source
therefore recompiles every kernel, and two source versions (two checkouts, or switching
branches) keep separate caches instead of overwriting each other.

Where the caches live (:func:`cache_mode`), always in a ``numba-<hash>`` folder:

* ``NUMBA_CACHE_DIR`` set: under it, one folder per source folder (numba's own layout for that
  variable);
* else, a source checkout whose package folder is writable: ``<module dir>/__pycache__/``;
* else (an installed package in site-packages, or a read-only folder): numba's user-wide cache
  folder (``~/.cache/numba`` on Linux). Nothing is ever written into site-packages.

The first compilation of a kernel in a process prints one line to stderr, so a cold first run
(minutes of CPU) never looks hung; a warm cache loads without compiling and prints nothing.
:func:`install` must run before the first ``@njit(cache=True)`` decorator of the package
executes; ``aerobat_gym/physics/__init__.py`` calls it first thing.
"""

from __future__ import annotations

import hashlib
import os
import sys
import sysconfig
import tempfile
import warnings
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent

#: CPU seconds a first run (``gym.make`` + ``reset`` + ``step``, serial) spends compiling with
#: an empty cache (docs/benchmarks.md, "Compile time": 66-70 s on a loaded 2-core machine);
#: the first-run note quotes it.
FIRST_RUN_COMPILE_SECONDS = 70
#: Name of the file that marks a cache folder as filled by a finished compilation.
MARKER = "compiled"


def kernel_sources() -> list[Path]:
    """Sorted source files whose edits must invalidate the compiled kernels: ``params.py`` and
    every module of the package that imports numba."""
    files = [PACKAGE_DIR / "params.py"]
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        if path.name != Path(__file__).name and "numba" in path.read_text(encoding="utf-8"):
            files.append(path)
    return sorted(set(files))


def source_hash() -> str:
    """Hex digest over the names and contents of :func:`kernel_sources`."""
    h = hashlib.sha256()
    for path in kernel_sources():
        h.update(str(path.relative_to(PACKAGE_DIR)).encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def in_site_packages(path: Path) -> bool:
    """True when ``path`` lies in an installation folder of Python packages (site-packages,
    dist-packages, or this interpreter's purelib/platlib)."""
    path = Path(path).resolve()
    if any(part in ("site-packages", "dist-packages") for part in path.parts):
        return True
    for key in ("purelib", "platlib"):
        lib = sysconfig.get_paths().get(key)
        if lib and path.is_relative_to(Path(lib).resolve()):
            return True
    return False


def package_writable() -> bool:
    """True when the package folder accepts new files (a source checkout, not a read-only
    install)."""
    return os.access(PACKAGE_DIR, os.W_OK | os.X_OK)


def cache_mode() -> str:
    """Where the caches go: ``"NUMBA_CACHE_DIR"``, ``"in-tree"`` or ``"user-wide"`` (see the
    module docstring)."""
    from numba.core import config

    if getattr(config, "CACHE_DIR", ""):
        return "NUMBA_CACHE_DIR"
    if package_writable() and not in_site_packages(PACKAGE_DIR):
        return "in-tree"
    return "user-wide"


def _user_wide_root() -> Path:
    from numba.misc.appdirs import AppDirs

    return Path(AppDirs(appname="numba", appauthor=False).user_cache_dir)


def _subpath(py_file: Path) -> str:
    """numba's folder name for a source folder in a shared cache root: the folder's name and
    a hash of its absolute path (so two checkouts never share a folder)."""
    folder = os.path.dirname(os.path.abspath(py_file))
    return os.path.basename(folder) + "_" + hashlib.sha1(folder.encode()).hexdigest()


def cache_folder(py_file: Path, mode: str, tag: str) -> Path:
    """The cache folder of the kernels defined in ``py_file`` for a cache ``mode``
    (:func:`cache_mode`) and source tag ``numba-<hash>``."""
    if mode == "NUMBA_CACHE_DIR":
        from numba.core import config

        return Path(getattr(config, "CACHE_DIR", "")) / _subpath(py_file) / tag
    if mode == "in-tree":
        return Path(py_file).parent / "__pycache__" / tag
    if mode == "user-wide":
        return _user_wide_root() / _subpath(py_file) / tag
    raise ValueError(f"cache mode must be NUMBA_CACHE_DIR, in-tree or user-wide, got {mode!r}")


def _writable_folder(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def _ours(py_file: str) -> bool:
    try:
        return Path(py_file).resolve().is_relative_to(PACKAGE_DIR)
    except (OSError, ValueError):
        return False


class _State:
    """What :func:`install` decided (one per process)."""

    digest: str | None = None
    mode: str = ""
    tag: str = ""
    marker: Path | None = None  # the marker file of this source version's cache
    announced = False  # the first-compilation note was printed in this process
    depth = 0  # nesting of the package's compilations in progress


def marker_path() -> Path | None:
    """The file whose presence says this source version's kernels were compiled into the cache
    once (None before :func:`install`)."""
    return _State.marker


def _announce(name: str) -> None:
    if _State.announced:
        return
    _State.announced = True
    marker = _State.marker
    if marker is not None and marker.exists():
        what = f"compiling {name} (not in the cache yet; cached afterwards) ..."
    else:
        what = (
            "compiling the physics kernels (first run on this machine, about "
            f"{FIRST_RUN_COMPILE_SECONDS} s of CPU; cached afterwards) ..."
        )
    print(f"aerobat_gym: {what}", file=sys.stderr, flush=True)


def _compile_listener(base):
    class _Announcer(base):  # type: ignore[misc, valid-type]
        """Prints the first-compilation note before the package's first kernel compiles (a
        cache hit raises no compile event) and writes the marker once the outermost
        compilation has succeeded."""

        def on_start(self, event):
            if not _is_ours(event):
                return
            if _State.depth == 0:
                disp = event.data["dispatcher"]
                _announce(getattr(disp.py_func, "__qualname__", "a kernel"))
            _State.depth += 1

        def on_end(self, event):
            if not _is_ours(event):
                return
            _State.depth -= 1
            marker = _State.marker
            done = _State.depth == 0 and not _failed(event)
            if done and marker is not None and not marker.exists():
                try:
                    marker.parent.mkdir(parents=True, exist_ok=True)
                    marker.write_text(f"{_State.digest}\n")
                except OSError:  # a read-only cache only repeats the note
                    pass

    return _Announcer()


def _failed(event) -> bool:
    """Whether a compile event ended in an exception. Read from the exception triple itself:
    numba 0.68's ``Event.is_failed`` is True exactly when there was *no* exception."""
    exc: tuple | None = getattr(event, "_exc_details", None)
    return bool(exc) and exc is not None and exc[0] is not None


def _is_ours(event) -> bool:
    data = event.data or {}
    disp = data.get("dispatcher")
    module = getattr(getattr(disp, "py_func", None), "__module__", "") or ""
    return module == "aerobat_gym" or module.startswith("aerobat_gym.")


def install() -> str | None:
    """Put the package's cache locator first in numba's list and register the note printed
    while the kernels compile (idempotent).

    Returns the source hash the caches are keyed to, or None when this numba version has no
    locator hook (then a warning says that stale caches are possible).
    """
    if _State.digest is not None:
        return _State.digest
    try:
        from numba.core import caching, event
    except ImportError:  # pragma: no cover - numba always has numba.core.caching
        return None
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    base = getattr(caching, "_CacheLocator", None)
    if impl is None or base is None or not hasattr(impl, "_locator_classes"):  # pragma: no cover
        warnings.warn(
            "this numba version has no cache-locator hook: after editing a kernel, set "
            "NUMBA_CACHE_DIR to a fresh folder, or cached callers may run old code",
            RuntimeWarning,
            stacklevel=2,
        )
        return None
    digest = source_hash()
    tag = f"numba-{digest[:16]}"
    mode = cache_mode()

    class _Keyed(base):  # type: ignore[misc, valid-type]
        """The package's kernels: cache folder by :func:`cache_folder`, stamp by the source
        hash. Falls back to the user-wide folder, then a temporary one, when the chosen folder
        is not writable, so numba's own locators (which would write into site-packages) never
        see the package's files."""

        def __init__(self, py_func, py_file, folder):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = str(folder)

        def get_cache_path(self):
            return self._cache_path

        def get_source_stamp(self):
            return digest

        def get_disambiguator(self):
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            if not _ours(py_file):
                return None
            for folder in _candidates(Path(py_file)):
                if _writable_folder(folder):
                    return cls(py_func, py_file, folder)
            return None

    def _candidates(py_file: Path) -> list[Path]:
        modes = [mode] + (["user-wide"] if mode != "user-wide" else [])
        folders = [cache_folder(py_file, m, tag) for m in modes]
        uid = getattr(os, "getuid", lambda: 0)()
        tmp = Path(tempfile.gettempdir()) / f"aerobat_gym-numba-{uid}"
        return [*folders, tmp / _subpath(py_file) / tag]

    impl._locator_classes = [_Keyed, *impl._locator_classes]
    _State.digest, _State.mode, _State.tag = digest, mode, tag
    _State.marker = cache_folder(PACKAGE_DIR / "__init__.py", mode, tag) / MARKER
    event.register("numba:compile", _compile_listener(event.Listener))
    return digest
