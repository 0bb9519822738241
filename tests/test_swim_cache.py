"""Finished points from the cache (``bem.swim_cache``, ``bem.sweep`` with ``cache_dir``): the key
changes with every input of a swim and not when the same swimmer is built again; an entry gives back
the SwimResult bit for bit; a sweep started again sends no work for finished points, an interrupted
one runs only the missing points, a corrupt entry is named, recomputed and replaced; ``bem sweep
--cache`` reports the points it read.

Tiny settings (two-spheres of 20 + 20 elements, K = 4 samples): the tests check the bookkeeping, not
the BEM.  The cluster listens on 127.0.0.1 only.
"""
from __future__ import annotations

import dataclasses
import importlib
import json
import re
from dataclasses import replace

import numpy as np
import pytest

from bem.geometry import Surface
from bem.sweeps import local_client, run_points, summary, sweep
from bem.swimming import swim
from bem.swim_cache import entry_path, read_swim, swim_key, write_swim
from cli.main import main
from validation.paper_swimmers import deforming_sphere, squirmer, two_spheres

SWEEP = importlib.import_module("bem.sweeps")
SAMPLES = 4
BETAS = (1.5, 2.0, 3.0)
SAME = 1e-12
"""Same arithmetic in another process: nothing but round-off may differ (tests/test_sweep.py)."""
SPEED = 0.5
"""Largest speed of the stroke, At a omega / 2 (a = omega = At = 1)."""


def build(parameters: dict):
    """The tiny two-sphere swimmer at ``parameters`` (a sweep's builder)."""
    return two_spheres(subdivisions=0, **parameters).swimmer


def moved_node(swimmer, shift: float):
    """``swimmer`` with the x coordinate of one node of its first part moved by ``shift``."""
    part = swimmer.parts[0]
    nodes = part.surface.nodes.copy()
    nodes[3, 0] += shift
    surface = Surface(nodes, part.surface.elements, part.surface.body)
    return replace(swimmer, parts=(replace(part, surface=surface), *swimmer.parts[1:]))


def test_key_changes_with_every_input_and_not_on_rebuild() -> None:
    base = build({})
    key = swim_key(base, SAMPLES)
    assert swim_key(build({}), SAMPLES) == key  # built again: new closures, same swimmer
    assert swim_key(replace(base), SAMPLES) == key
    assert swim_key(replace(base, fluid_density=0.0), SAMPLES) == key  # the default leaves keys as they were
    changed = {
        "density": replace(base, density=base.density * (1 + 1e-12)),
        "gravity": replace(base, gravity=np.array([0.0, 0.0, -1e-3])),
        "fluid density": replace(base, fluid_density=1e-12),
        "Re_p": base.with_re_p(0.02),
        "length": replace(base, length=1.1),
        "viscosity": replace(base, viscosity=1.1),
        "period": replace(base, period=base.period * (1 + 1e-12)),
        "free": replace(base, free=np.array([False, False, True, False, False, False])),
        "one node": moved_node(base, 1e-12),
        "shape": build({"beta": 1.5}),
    }
    keys = {name: swim_key(swimmer, SAMPLES) for name, swimmer in changed.items()}
    keys["samples"] = swim_key(base, SAMPLES + 1)
    keys["solver"] = swim_key(base, SAMPLES, solver="direct")
    keys["periods"] = swim_key(base, SAMPLES, periods=100)
    assert key not in keys.values() and len(set(keys.values())) == len(keys), keys
    # the slip speed enters through the surface velocity it prescribes; a deforming stroke through its nodes
    slipping = swim_key(squirmer(slip=0.1, subdivisions=0).swimmer, SAMPLES)
    assert swim_key(squirmer(slip=0.1, subdivisions=0).swimmer, SAMPLES) == slipping
    assert swim_key(squirmer(slip=0.1 * (1 + 1e-12), subdivisions=0).swimmer, SAMPLES) != slipping
    still = squirmer(slip=0.1, subdivisions=0).swimmer
    assert swim_key(replace(still, parts=(replace(still.parts[0], slip=None),)), SAMPLES) != slipping
    breathing = swim_key(deforming_sphere(eps=0.1, subdivisions=0).swimmer, SAMPLES)
    assert swim_key(deforming_sphere(eps=0.1, subdivisions=0).swimmer, SAMPLES) == breathing
    assert swim_key(deforming_sphere(eps=0.1 * (1 + 1e-12), subdivisions=0).swimmer, SAMPLES) != breathing


def assert_identical(a, b, where: str = "result") -> None:
    """Two trees of dataclasses, arrays, tuples and scalars equal bit for bit (NaN equal to NaN)."""
    assert type(a) is type(b), where
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            assert_identical(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True), where
    elif isinstance(a, tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_identical(x, y, f"{where}[{i}]")
    else:
        assert a == b or (a != a and b != b), where


@pytest.fixture(scope="module")
def result():
    """One tiny swim in this process (beta = 2, the builder's default)."""
    return swim(build({}), SAMPLES, workers=1)


def test_entry_gives_the_result_back_bit_for_bit(result, tmp_path) -> None:
    key = swim_key(build({}), SAMPLES)
    assert read_swim(tmp_path, key) is None
    path = write_swim(tmp_path, key, result, "tcp://127.0.0.1:1")
    assert path == entry_path(tmp_path, key) and [p.name for p in tmp_path.iterdir()] == [path.name]
    back, worker = read_swim(tmp_path, key)
    assert worker == "tcp://127.0.0.1:1"
    assert_identical(back, result)


@pytest.mark.parametrize("damage", ["truncate", "garbage", "checksum", "another key"])
def test_a_corrupt_entry_is_named_and_not_used(result, tmp_path, damage) -> None:
    key = swim_key(build({}), SAMPLES)
    path = write_swim(tmp_path, key, result, "w")
    if damage == "truncate":
        path.write_bytes(path.read_bytes()[:300])
    elif damage == "garbage":
        path.write_bytes(b"not a numpy file")
    elif damage == "checksum":
        with np.load(path) as data:
            arrays = dict(data)
        arrays["array0"] = arrays["array0"] * (1 + 1e-9)  # the first array of the result (net velocity)
        np.savez(path, **arrays)
    else:  # a whole entry of another swimmer under this key's name
        other = write_swim(tmp_path, swim_key(build({"beta": 1.5}), SAMPLES), result, "w")
        other.replace(path)
    with pytest.warns(UserWarning, match=f"cache entry {path} is corrupt"):
        assert read_swim(tmp_path, key) is None


class Counting:
    """A Dask client that counts the points submitted to it (and hands them to ``client``)."""

    def __init__(self, client) -> None:
        self.client, self.submitted = client, 0

    def map(self, function, points, **kwargs):
        points = list(points)
        self.submitted += len(points)
        return self.client.map(function, points, **kwargs)

    def cancel(self, futures) -> None:
        self.client.cancel(futures)


class NoWork:
    """A client that refuses any work: proof that nothing was sent."""

    def map(self, *args, **kwargs):
        raise AssertionError("a point was submitted")

    def cancel(self, futures) -> None:
        raise AssertionError("nothing to cancel")


@pytest.fixture(scope="module")
def client():
    with local_client(2) as c:
        yield c


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("point-cache")


@pytest.fixture(scope="module")
def first(client, cache) -> dict:
    """A sweep interrupted after two of its three points: beta -> SweepPoint."""
    counting = Counting(client)
    points = run_points(build, {"beta": list(BETAS[:2])}, SAMPLES, client=counting, cache_dir=cache)
    assert counting.submitted == 2 and not any(p.cached for p in points)
    return {p.parameters["beta"]: p for p in points}


def test_an_interrupted_sweep_runs_only_the_missing_point(client, cache, first) -> None:
    counting = Counting(client)
    points = run_points(build, {"beta": list(BETAS)}, SAMPLES, client=counting, cache_dir=cache)
    assert counting.submitted == 1
    assert [p.parameters for p in points] == [{"beta": b} for b in BETAS]
    assert [p.cached for p in points] == [True, True, False]
    for point in points[:2]:
        before = first[point.parameters["beta"]]
        assert point.workers == before.workers
        assert_identical(point.result, before.result)
    assert points[2].workers[0] in client.scheduler_info()["workers"]
    expected = summary(swim(build({"beta": 3.0}), SAMPLES, workers=1))
    for key, value in summary(points[2].result).items():
        if "net_" in key or key in ("Re_p", "period"):  # the motion (flat names: bem.results.flatten)
            scale = SPEED / expected["Re_p"] if "per_Re_p" in key else SPEED
            assert value == pytest.approx(expected[key], rel=SAME, abs=SAME * scale), key


def test_a_finished_sweep_sends_no_work(cache, first, monkeypatch, capsys) -> None:
    again = run_points(build, {"beta": list(BETAS)}, SAMPLES, client=NoWork(), cache_dir=cache, progress=True)
    assert all(p.cached for p in again) and "3/3" in capsys.readouterr().err
    for point in again[:2]:
        assert_identical(point.result, first[point.parameters["beta"]].result)
    # without a client: no local cluster is started either
    monkeypatch.setattr(SWEEP, "local_client", lambda workers: pytest.fail("a local cluster was started"))
    records = sweep(build, {"beta": list(BETAS)}, SAMPLES, cache_dir=cache)
    assert [r["cached"] for r in records] == [True] * 3
    assert [r["workers"] for r in records] == [p.workers[0] for p in again]


def test_a_corrupt_point_is_recomputed_and_replaced(client, cache, first) -> None:
    path = entry_path(cache, swim_key(build({"beta": 2.0}), SAMPLES))
    path.write_bytes(b"garbage")
    counting = Counting(client)
    with pytest.warns(UserWarning, match=f"cache entry {path} is corrupt"):
        points = run_points(build, {"beta": list(BETAS)}, SAMPLES, client=counting, cache_dir=cache)
    assert counting.submitted == 1 and [p.cached for p in points] == [True, False, True]
    assert summary(points[1].result)["net_velocity.z"] == pytest.approx(
        summary(first[2.0].result)["net_velocity.z"], rel=SAME, abs=SAME * SPEED)
    stored, worker = read_swim(cache, swim_key(build({"beta": 2.0}), SAMPLES))  # replaced by a good entry
    assert worker == points[1].workers[0]
    assert_identical(stored, points[1].result)


def test_cli_sweep_reads_the_points_the_library_stored(cache, first, capsys) -> None:
    """The CLI builds its swimmers from a spec; the key is the built swimmer's, so the entries the library
    stored serve it (the finished points are read, the local cluster gets no work)."""
    code = main(["sweep", "--vary", "beta=1.5,2", "--subdivisions", "0", "--samples", str(SAMPLES),
                 "--workers", "1", "--cache", str(cache), "--json", "--quiet"])
    out, err = capsys.readouterr()
    assert code == 0, err
    points = json.loads(out)["points"]
    assert [p["cached"] for p in points] == [True, True]
    for point in points:
        stored, worker = read_swim(cache, swim_key(build(point["parameters"]), SAMPLES))
        assert point["workers"] == [worker]
        assert point["net_velocity"] == stored.net_velocity.tolist()
        assert point["first_order"]["net_velocity_per_Re_p"] == stored.net_velocity_per_re_p.tolist()
    # the table marks a point read from the cache; a corrupt entry is one warning line, and recomputed
    corrupt = entry_path(cache, swim_key(build({"beta": 2.0}), SAMPLES))
    corrupt.write_bytes(b"garbage")
    code = main(["sweep", "--vary", "beta=1.5,2", "--subdivisions", "0", "--samples", str(SAMPLES),
                 "--workers", "1", "--cache", str(cache), "--quiet"])
    out, err = capsys.readouterr()
    assert code == 0
    assert re.fullmatch(f"bem sweep: warning: cache entry {re.escape(str(corrupt))} is corrupt "
                        r"\(unreadable: \w+\): recomputing and replacing it\n", err), err
    rows = [line.split() for line in out.splitlines()[1:3]]
    assert rows[0][-3:] == [points[0]["workers"][0], "(cached)", "ok"]
    assert rows[1][-1] == "ok" and "(cached)" not in rows[1]
    assert read_swim(cache, swim_key(build({"beta": 2.0}), SAMPLES)) is not None
