"""``physics.compiled``: a program compiled once is kept on disk and loaded by a later process
(a new ``Program`` stands for one) instead of being traced, also loaded ahead by ``prefetch``;
the key tells shapes apart; a torn file, or the store turned off, only costs a trace; a program
split over several devices is loaded onto the same ones."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from physics import compiled


@pytest.fixture
def store(tmp_path, monkeypatch):
    monkeypatch.setenv("POOLBOT_JAX_CACHE", str(tmp_path))
    monkeypatch.setattr(compiled, "_prefetched", {})
    monkeypatch.setattr(compiled, "_session", [])
    monkeypatch.setattr(compiled, "_purpose", None)
    return tmp_path / compiled.STORE


def traced_counter():
    """A function that counts how often JAX traces it."""
    count = []

    def f(x, k):
        count.append(1)
        return jnp.cumsum(x * k["scale"]) + k["shift"]

    return f, count


ARGS = (np.arange(5.0), {"scale": np.float64(2.0), "shift": np.float64(1.0)})
EXPECTED = np.cumsum(np.arange(5.0) * 2.0) + 1.0


def test_a_later_process_loads_the_program_instead_of_tracing(store):
    f, traced = traced_counter()
    first = compiled.jit(f, "cumsum", 1)
    np.testing.assert_allclose(first(*ARGS), EXPECTED)
    assert len(traced) == 1 and len(list(store.glob("cumsum-*"))) == 1
    f2, traced2 = traced_counter()
    later = compiled.jit(f2, "cumsum", 1)  # as in a new process
    np.testing.assert_allclose(later(*ARGS), EXPECTED)
    np.testing.assert_allclose(later(np.ones(5), ARGS[1]), np.cumsum(np.full(5, 2.0)) + 1.0)
    assert later.loaded == 1 and traced2 == [], "the kept program was traced again"
    other = compiled.jit(f2, "cumsum", 1)
    other(np.arange(7.0), ARGS[1])  # another shape: another program
    assert len(traced2) == 1 and len(list(store.glob("cumsum-*"))) == 2
    static = compiled.jit(f2, "cumsum", 2)  # other static settings: not the same program
    static(*ARGS)
    assert static.loaded == 0


def test_a_torn_file_is_traced_afresh_and_rewritten(store):
    f, _ = traced_counter()
    compiled.jit(f, "torn")(*ARGS)
    (path,) = store.glob("torn-*")
    path.write_bytes(path.read_bytes()[:100])
    f2, traced = traced_counter()
    again = compiled.jit(f2, "torn")
    np.testing.assert_allclose(again(*ARGS), EXPECTED)
    assert again.loaded == 0 and len(traced) == 1
    assert compiled.jit(f2, "torn")(*ARGS) is not None and path.stat().st_size > 100


def test_with_the_cache_off_nothing_is_kept(tmp_path, monkeypatch):
    monkeypatch.setenv("POOLBOT_JAX_CACHE", "")
    f, _ = traced_counter()
    np.testing.assert_allclose(compiled.jit(f, "off")(*ARGS), EXPECTED)
    assert not list(tmp_path.rglob("*" + compiled.SUFFIX))


def test_a_split_program_is_loaded_onto_its_devices(store):
    from jax.sharding import Mesh
    from jax.sharding import PartitionSpec as P

    devices = jax.devices()
    assert len(devices) >= 2, "physics.jaxconfig gives one CPU device per core"

    def local(x):
        return jnp.cumsum(x, axis=1)

    mesh = Mesh(np.array(devices[:2]), ("d",))
    split = jax.shard_map(local, mesh=mesh, in_specs=P("d"), out_specs=P("d"))
    x = np.arange(8.0).reshape(2, 4)
    compiled.jit(split, "split2")(x)
    later = compiled.jit(split, "split2")
    np.testing.assert_allclose(later(x), np.cumsum(x, axis=1))
    assert later.loaded == 1
    single = compiled.jit(lambda x: x * 2, "single")  # beside it, a one-device program
    single(x)
    np.testing.assert_allclose(compiled.jit(lambda x: x * 2, "single")(x), x * 2)


def test_prefetch_loads_the_programs_the_last_run_of_the_command_used_in_order(store,
                                                                             monkeypatch):
    compiled.prefetch("plan")  # a first run: nothing to load yet
    assert compiled._prefetched == {}
    f, _ = traced_counter()
    second = compiled.jit(lambda x: x * 3, "second")
    compiled.jit(f, "ahead")(*ARGS)  # used first
    second(np.arange(3.0))
    compiled.jit(f, "ahead")(*ARGS)  # again: still first
    names = [p.name for p in sorted(store.glob("*" + compiled.SUFFIX), key=lambda p: p.name)]
    ahead, later_name = names  # "ahead-…" sorts before "second-…"
    assert (store / compiled.RECENT.format("plan")).read_text().split() == [ahead, later_name]
    assert not (store / compiled.RECENT.format("serve")).exists()

    monkeypatch.setattr(compiled, "_session", [])  # as a new process starts
    compiled.prefetch("serve")  # another command's programs are not loaded ahead
    assert compiled._prefetched == {}
    compiled.prefetch("plan")
    assert list(compiled._prefetched) == [store / ahead, store / later_name]
    f2, traced = traced_counter()
    later = compiled.jit(f2, "ahead")
    np.testing.assert_allclose(later(*ARGS), EXPECTED)
    assert later.loaded == 1 and traced == [] and list(compiled._prefetched) == [
        store / later_name]


def test_the_fingerprint_covers_the_simulators_source_and_not_the_planners():
    from pathlib import Path

    root = Path(compiled.__file__).resolve().parent
    names = {str(p.relative_to(root)) for p in compiled._imported_files(root / "simulator.py",
                                                                       root)}  # fmt: skip
    assert {"simulator.py", "sim/queue.py", "sim/events.py", "roots.py"} <= names
    assert "planner.py" not in names  # a planner edit keeps the kept programs


def test_a_benchmark_that_turns_the_cache_off_compiles(store):
    from physics.jaxconfig import disable_compilation_cache

    f, _ = traced_counter()
    compiled.jit(f, "bench")(*ARGS)
    was = jax.config.jax_enable_compilation_cache
    try:
        disable_compilation_cache()  # as poolbot bench physics does for its compile figure
        f2, traced = traced_counter()
        fresh = compiled.jit(f2, "bench")
        np.testing.assert_allclose(fresh(*ARGS), EXPECTED)
        assert fresh.loaded == 0 and len(traced) == 1
    finally:
        jax.config.update("jax_enable_compilation_cache", was)
