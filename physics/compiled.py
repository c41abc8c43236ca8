"""The simulator's compiled programs kept on disk, so that a new process neither traces nor
compiles them.

JAX's persistent compilation cache (``physics.jaxconfig``) saves the XLA compile, but a new
process still traces the simulator's Python into a program and lowers it before it can look the
program up: seconds for the simulator's big ``while_loop`` programs, most of a warm ``poolbot
plan``. :func:`jit` is ``jax.jit`` that keeps each program it compiles as a serialized
executable in ``<cache>/executables/`` and loads it in a later process instead of tracing.

A program's file is keyed by everything that shapes it: its name and static settings, the tree
and shapes/dtypes of its arguments, JAX's and jaxlib's versions, the platform and its devices,
the XLA and x64 flags, and a fingerprint of the source the programs are traced from (the
simulator and the ``physics`` modules it imports: an edit there retraces once). Any failure to
load or save falls back to tracing: the store can only save time. Off when the compilation
cache is off (``POOLBOT_JAX_CACHE=``).

:func:`prefetch` (``purpose``: the command, e.g. ``"plan"``) starts loading, in a background
thread, the programs the last run of the same command used, in the order it first called them
(``<cache>/executables/recent-<purpose>.txt``), so that a command's imports and input reading
overlap the loading, and the first program needed is the first loaded; a program it did not
foresee is loaded or compiled when called. Each load costs CPU (about 0.4 s for a simulator
program on a 2-core machine): programs of other commands, or of this one with other shapes, are
not loaded ahead.

The files are executables: like JAX's own cache, they are trusted as the user's own files.
"""

from __future__ import annotations

import ast
import hashlib
import logging
import os
import pickle
import sys
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from functools import cache
from pathlib import Path

from physics import jaxconfig

STORE = "executables"  # sub-folder of the compilation cache
TRACED_FROM = "simulator.py"  # the module whose imports make the source fingerprint
KEEP = 48  # files kept in the store; the least recently used go first
RECENT = "recent-{}.txt"  # per purpose: the files its last run used, in first-use order
RECENT_KEPT = 6
SUFFIX = ".jaxexe"
COMPILING = "compiling program"  # the debug line logged before a program is traced
FORMAT = 2  # of the file: pickled (payload, in_tree, out_tree, device ids); bump on a change

log = logging.getLogger(__name__)
_switching = threading.Lock()  # one compile at a time turns JAX's persistent cache off
_loading = threading.Lock()  # one program deserialized at a time
_prefetched: dict[Path, Future] = {}  # file -> its loading, started by prefetch()
_compiling_fresh = False  # within _fresh_compile
_purpose: str | None = None  # what prefetch() was told this process is
_session: list[str] = []  # the files this process used, in first-use order


def store_dir() -> Path | None:
    """The folder of the kept programs, None when the compilation cache is off (also when
    ``jaxconfig.disable_compilation_cache`` turned it off for a benchmark's compile time)."""
    path = jaxconfig.cache_dir()
    if not path:
        return None
    if "jax" in sys.modules and not _compiling_fresh:
        import jax

        if not jax.config.jax_enable_compilation_cache:
            return None
    return Path(path) / STORE


@cache
def source_fingerprint() -> str:
    """A hash of the source the simulator's programs are traced from: ``physics/simulator.py``
    and every module of ``physics`` it imports, directly or not (the planner, the rules and the
    rest are not, so editing them keeps the kept programs). Code traced from other source is
    never loaded."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in _imported_files(root / TRACED_FROM, root):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _imported_files(start: Path, root: Path) -> list[Path]:
    """``start`` and the files of the ``physics`` modules it imports, transitively (read from
    the source, so that an import inside a function counts too)."""
    seen, todo = set(), [start]
    while todo:
        path = todo.pop()
        if path in seen or not path.is_file():
            continue
        seen.add(path)
        for node in ast.walk(ast.parse(path.read_bytes())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            for name in names:
                parts = name.split(".")
                if parts[0] != root.name:
                    continue
                if len(parts) > 1:  # not physics/__init__.py, which only names the API
                    base = root.joinpath(*parts[1:])
                    todo += [base.with_suffix(".py"), base / "__init__.py"]
    return sorted(seen)


@cache
def _environment() -> tuple:
    import jax
    import jaxlib

    devices = jax.devices()
    return (
        FORMAT, jax.__version__, jaxlib.__version__, devices[0].platform,
        tuple(d.device_kind for d in devices), os.environ.get("XLA_FLAGS", ""),
        bool(jax.config.jax_enable_x64), source_fingerprint(),
    )  # fmt: skip


def _leaf_signature(leaf) -> tuple:
    if isinstance(leaf, (bool, int, float, complex)):  # weakly typed scalars
        return ("py", type(leaf).__name__)
    import numpy as np

    dtype = getattr(leaf, "dtype", None)
    if dtype is None:
        leaf = np.asarray(leaf)
        dtype = leaf.dtype
    return (tuple(leaf.shape), str(dtype), bool(getattr(leaf, "weak_type", False)))


def signature(name: str, static: tuple, args: tuple) -> str:
    """The key of the program ``name`` (with ``static`` settings) for ``args``."""
    import jax

    leaves, tree = jax.tree.flatten(args)
    text = repr((name, static, str(tree), [_leaf_signature(x) for x in leaves], _environment()))
    return hashlib.sha256(text.encode()).hexdigest()[:32]


class Program:
    """``jax.jit(fn)`` whose compiled executables are loaded from, and saved to, the store."""

    def __init__(self, fn, name: str, static: tuple = ()):
        import jax

        self.name = name
        self.static = tuple(static)
        self._jit = jax.jit(fn)
        self._ready: dict[str, object] = {}  # signature -> a callable compiled program
        self.loaded = 0  # programs this process loaded from the store (for tests, benches)
        self._lock = threading.Lock()

    def __call__(self, *args):
        key = signature(self.name, self.static, args)
        program = self._ready.get(key)
        if program is None:
            with self._lock:  # a second caller waits for the first one's program
                program = self._ready.get(key)
                if program is None:
                    program = self._ready[key] = self._load(key) or self._compile(key, args)
        return program(*args)

    def _path(self, key: str) -> Path | None:
        folder = store_dir()
        return folder / f"{self.name}-{key}{SUFFIX}" if folder else None

    def _load(self, key: str):
        path = self._path(key)
        if path is None:
            return None
        started = _prefetched.pop(path, None)
        program = started.result() if started is not None else _read(path)
        if program is not None:
            self.loaded += 1
            _used(path)
        return program

    def _compile(self, key: str, args: tuple):
        path = self._path(key)
        if path is None:
            return self._jit
        log.debug("%s %s", COMPILING, self.name)  # app.cli.progress tells the user
        with _fresh_compile():
            compiled = self._jit.lower(*args).compile()
        try:
            from jax.experimental.serialize_executable import serialize

            _save(path, pickle.dumps((*serialize(compiled), _device_ids(compiled))))
            _used(path)
        except Exception as exc:  # unserializable, a full or read-only disk: still runs
            log.debug("compiled program %s not saved: %s", path, exc)
        return _Placed(compiled)


class _Placed:
    """A compiled program that places its arguments as it was compiled to take them (a loaded
    executable does not spread a host array over its devices by itself)."""

    def __init__(self, compiled):
        self.compiled = compiled
        self.shardings = compiled.input_shardings[0]

    def __call__(self, *args):
        import jax

        return self.compiled(*jax.device_put(args, self.shardings))


def _read(path: Path):
    """The program kept in ``path``, None when there is none or it cannot be loaded."""
    if not path.is_file():
        return None
    try:
        import jax
        from jax.experimental.serialize_executable import deserialize_and_load

        payload, in_tree, out_tree, device_ids = pickle.loads(path.read_bytes())
        by_id = {d.id: d for d in jax.devices()}
        devices = [by_id[i] for i in device_ids]
        with _loading:  # XLA's loader is not safe to run in two threads at once (SIGSEGV)
            program = _Placed(
                deserialize_and_load(payload, in_tree, out_tree, execution_devices=devices)
            )
        os.utime(path)  # recently used: kept by the pruning
    except Exception as exc:  # a stale or torn file: trace afresh, it is rewritten
        log.debug("compiled program %s not loaded: %s", path, exc)
        return None
    return program


def prefetch(purpose: str) -> None:
    """Start loading the programs the last run of ``purpose`` used, in the background, in the
    order it first used them (idempotent); this run's use is noted for the next one."""
    global _purpose
    _purpose = purpose
    folder = store_dir()
    if folder is None or _prefetched:
        return
    try:
        names = (folder / RECENT.format(purpose)).read_text().split()
    except OSError:
        return
    paths = [folder / n for n in names[:RECENT_KEPT] if n.endswith(SUFFIX)]
    if not paths:
        return
    import jax

    import physics.simulator  # noqa: F401  (see below)

    # The kept trees name the simulator's classes: unpickled in the loading thread while the
    # main thread imports the same modules, the circular physics.sim imports met half-made
    # modules (ImportError). The main thread imports them first, and the backend once.
    jax.devices()
    pool = ThreadPoolExecutor(1, thread_name_prefix="poolbot-prefetch")  # see _loading
    for path in paths:
        _prefetched[path] = pool.submit(_read, path)
    pool.shutdown(wait=False)


def _used(path: Path) -> None:
    """Note that this process used ``path``: the list :func:`prefetch` reads next time."""
    if path.name in _session:
        return
    _session.append(path.name)
    if _purpose is None:
        return
    recent = path.parent / RECENT.format(_purpose)
    try:
        tmp = recent.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text("\n".join(_session[:RECENT_KEPT]) + "\n")
        os.replace(tmp, recent)
    except OSError as exc:  # a read-only cache: no prefetch next time, nothing else
        log.debug("recent programs not noted: %s", exc)


def _device_ids(compiled) -> list[int]:
    """The devices a compiled program runs on (one, or a split's mesh), by id: a program is
    loaded onto the same ones."""
    import jax

    shardings = jax.tree.leaves(compiled.input_shardings)
    return sorted({d.id for s in shardings for d in s.device_set})


@contextmanager
def _fresh_compile():
    """Compile without JAX's persistent cache: an executable loaded from there serializes
    without its code (loaded again, it fails: "Function ... not found"). A compile in another
    thread meanwhile also compiles afresh, which costs time only."""
    import jax
    from jax.experimental.compilation_cache import compilation_cache

    global _compiling_fresh
    with _switching:
        _compiling_fresh = True  # the cache is off for this compile only: the store stays on
        was = jax.config.jax_enable_compilation_cache
        jax.config.update("jax_enable_compilation_cache", False)
        compilation_cache.reset_cache()  # JAX decides once whether it uses the cache
        try:
            yield
        finally:
            jax.config.update("jax_enable_compilation_cache", was)
            compilation_cache.reset_cache()
            _compiling_fresh = False


def _save(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)  # a reader sees the whole file or none
    kept = sorted(path.parent.glob(f"*{SUFFIX}"), key=lambda p: p.stat().st_mtime, reverse=True)
    for old in kept[KEEP:]:
        old.unlink(missing_ok=True)


def jit(fn, name: str, *static) -> Program:
    """``jax.jit(fn)``, its compiled programs kept on disk under ``name`` and the ``static``
    settings closed over in ``fn`` (which the arguments do not show)."""
    return Program(fn, name, static)
