"""Parameter sweeps on Dask (``bem.sweep``, ``bem sweep``): equal to the points run one by one, on a
local cluster and on a real ``dask scheduler`` with two ``dask worker`` processes, through a worker's
death and a restart from the cache; the bad-input lines.

Coarse settings throughout (two-spheres, ``subdivisions = 1``: 160 elements, K = 8 samples): the tests
check the distribution, not the BEM (tests/test_swimmer.py and validation/ do that).  Every cluster
listens on 127.0.0.1 only.
"""
from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import sys
import threading
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from bem.stroke_solver import SentFactor, ensure_factor, factor_key, handed_factors, load_factor, read_factor
from bem.sweeps import local_client, run_points, summary, sweep
from bem.swimming import swim
from cli.main import main
from validation.paper_swimmers import two_spheres

SAMPLES = 8
BETAS = (1.5, 2.0)
GRID = {"beta": list(BETAS)}
ROOT = Path(__file__).resolve().parents[1]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SAME = 1e-12
"""Same arithmetic in another process: nothing but round-off may differ."""
SPEED = 0.5
"""Largest speed of the stroke, At a omega / 2 (each sphere's; a = omega = At = 1)."""


def build(parameters: dict):
    """The coarse two-sphere swimmer at ``parameters`` (a sweep's builder)."""
    return two_spheres(subdivisions=1, **parameters).swimmer


@pytest.fixture(scope="module")
def reference() -> dict:
    """The points of GRID run one after another in this process: beta -> summary."""
    return {beta: summary(swim(build({"beta": beta}), SAMPLES, workers=1)) for beta in BETAS}


@pytest.fixture(scope="module")
def client():
    with local_client(2) as c:
        yield c


def assert_same(record: dict, expected: dict) -> None:
    """Equal up to round-off: 1e-12 relative, or 1e-12 of the stroke's speed for the net motion
    (SPEED; over Re_p for the slopes).  A net velocity is a 2e-5 part of the stroke's speed, so the
    single-threaded BLAS of a Dask worker against this process's threaded one moves it by 6e-17 of
    SPEED, 3e-12 of itself (measured)."""
    for key, value in expected.items():
        if "net_" in key or key in ("Re_p", "period"):  # the motion (flat names: bem.results.flatten)
            scale = SPEED / expected["Re_p"] if "per_Re_p" in key else SPEED
            assert record[key] == pytest.approx(value, rel=SAME, abs=SAME * scale), key


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("sweep-cache")


def test_local_cluster_equals_in_process_and_resumes_from_the_cache(client, reference, cache) -> None:
    # a sweep interrupted after its beta = 2 point: only that point's towed solves are in the cache
    (done,) = run_points(build, {"beta": [2.0]}, SAMPLES, client=client, cache_dir=cache)
    assert_same(summary(done.result), reference[2.0])
    assert done.result.sampled.distinct_shapes == 5 and sum(r.solved for r in done.result.sampled.records) == 5
    # started again over the whole grid: beta = 2 is read back whole (the first run's result, worker
    # and records), beta = 1.5 is run and solves its 5 shapes
    points = run_points(build, GRID, SAMPLES, client=client, cache_dir=cache)
    assert [p.parameters for p in points] == [{"beta": b} for b in BETAS]
    for point in points:
        assert_same(summary(point.result), reference[point.parameters["beta"]])
        assert point.workers[0] in client.scheduler_info()["workers"]
    assert [p.cached for p in points] == [False, True]
    assert points[1].workers == done.workers and summary(points[1].result) == summary(done.result)
    solved = {p.parameters["beta"]: sum(r.solved for r in p.result.sampled.records) for p in points}
    assert solved == {1.5: 5, 2.0: 5}


def test_sweep_table_and_data_frame(client, reference, cache) -> None:
    pandas = pytest.importorskip("pandas")
    sweep(build, GRID, SAMPLES, client=client, cache_dir=cache)  # fills the cache when run alone
    frame = sweep(build, GRID, SAMPLES, client=client, cache_dir=cache, frame=True)  # all from the cache
    assert isinstance(frame, pandas.DataFrame) and list(frame.columns[:3]) == ["beta", "Re_p", "stroke"]
    assert frame.attrs["units"]["net_velocity.z"] == "length/time" and "beta" not in frame.attrs["units"]
    assert frame.attrs["Re_p"] == reference[2.0]["Re_p"] and frame.attrs["length"] == 1.0  # shared by the points
    records = frame.to_dict("records")
    for record, beta in zip(records, BETAS):
        assert record["beta"] == beta and record["cached"]
        assert_same(record, reference[beta])


def test_a_dead_worker_loses_nothing(client, reference) -> None:
    pids = client.run(os.getpid)
    outcome: dict = {}
    thread = threading.Thread(target=lambda: outcome.update(points=run_points(build, GRID, SAMPLES, client=client)))
    thread.start()
    deadline = time.monotonic() + 120
    busy: list = []
    while not busy and time.monotonic() < deadline:
        busy = [w for w, keys in client.processing().items() if keys and w in pids]
        time.sleep(0.05)
    assert busy, "no worker took a point"
    victim = busy[0]
    os.kill(pids[victim], signal.SIGKILL)
    thread.join(timeout=300)
    assert not thread.is_alive()
    points = outcome["points"]
    for point in points:
        assert_same(summary(point.result), reference[point.parameters["beta"]])
        assert victim not in point.workers  # the killed worker's point was redone elsewhere


def test_local_workers_are_single_threaded_and_leave_this_process_alone(monkeypatch) -> None:
    names = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MALLOC_TRIM_THRESHOLD_")
    for name in (*names, "MKL_NUM_THREADS", "PYTHONHASHSEED"):  # as a fresh shell has them (a restarted
        monkeypatch.delenv(name, raising=False)  # worker's nanny may have written them here earlier)
    before = dict(os.environ)
    with local_client(1) as client:
        (seen,) = client.run(lambda: {name: os.environ.get(name) for name in names}).values()
        # bem.sweeps.dask_setup ran as the worker started: the solver and its compiled kernels are loaded
        (kernels,) = client.run(lambda: [d.signatures != [] for d in _kernel_dispatchers()]).values()
        assert kernels and all(kernels)
        # a nanny writes the workers' environment into its own process: local_client puts ours back
        # (a nanny restarting a dead worker writes it again: put back when the cluster closes)
        assert dict(os.environ) == before
    assert dict(os.environ) == before
    # glibc's own adaptive trim threshold
    assert seen == {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                    "MALLOC_TRIM_THRESHOLD_": None}


def test_a_second_local_cluster_starts_without_a_port_warning(client, recwarn) -> None:
    """Each local cluster's scheduler serves its HTTP routes (no dashboard) on a free loopback port:
    one started beside another (a second sweep) does not make Dask warn that 8787 is in use."""
    with local_client(1):
        pass
    assert not [w for w in recwarn if "already in use" in str(w.message)]


def _kernel_dispatchers() -> list:
    import sys
    kernels = sys.modules.get("bem.kernels")
    return [] if kernels is None else [kernels.assemble_transpose, kernels.assemble_block_transpose]


def _free_ports(n: int) -> list[int]:
    import socket
    sockets = [socket.socket() for _ in range(n)]
    for s in sockets:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in sockets]
    for s in sockets:
        s.close()
    return ports


@pytest.fixture(scope="module")
def dask_cluster():
    """A ``dask scheduler`` and two ``dask worker`` processes (one thread each) on 127.0.0.1."""
    scheduler_port, *worker_ports = _free_ports(3)
    address = f"tcp://127.0.0.1:{scheduler_port}"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
           "NUMBA_NUM_THREADS": "1"}  # single-threaded workers, as docs/guide/sweeps.md starts them
    dask = [sys.executable, "-m", "dask"]  # the `dask` command of this Python
    processes = []
    try:
        processes.append(subprocess.Popen(
            [*dask, "scheduler", "--host", "127.0.0.1", "--port", str(scheduler_port),
             "--no-dashboard"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        for port in worker_ports:
            processes.append(subprocess.Popen(
                [*dask, "worker", address, "--nthreads", "1", "--no-nanny",
                 "--no-dashboard", "--host", "127.0.0.1", "--worker-port", str(port)],
                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client
        with Client(address, timeout=60) as c:
            c.wait_for_workers(2, timeout=120)
            workers = sorted(c.scheduler_info()["workers"])
        yield address, workers
    finally:  # the workers first: a worker whose scheduler is gone retries it before it exits
        for p in reversed(processes):
            p.terminate()
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_a_beta_sweep_with_a_cache_makes_one_factorization_in_all(client, tmp_path, capsys) -> None:
    """Issue 26 point 2: sphere b is sphere a scaled, so every beta reads sphere a's factor, built once
    in this process before the points are sent; without a cache it is sent to the workers by Dask."""
    grid = {"beta": [1.5, 2.0, 3.0]}
    alone = run_points(build, grid, SAMPLES, client=client)
    assert [p.factorizations for p in alone] == [1, 0, 0]
    assert [p.result.sampled.factorizations for p in alone] == [0, 0, 0]
    code = main(["sweep", "--vary", "beta=1.5,2,3", "--subdivisions", "1", "--samples", str(SAMPLES),
                 "--workers", "2", "--cache", str(tmp_path), "--json", "--quiet"])
    out, err = capsys.readouterr()
    assert code == 0, err
    report = json.loads(out)
    assert report["factorizations"] == 1 and len(list(tmp_path.glob("factor-*"))) == 1
    assert [p["linear_solver"]["factorizations"] for p in report["points"]] == [0, 0, 0]  # the workers read it
    for point, expected in zip(report["points"], alone):
        assert point["first_order"]["net_velocity_per_Re_p"][2] == pytest.approx(
            expected.result.net_velocity_per_re_p[2], rel=SAME)
    again = run_points(build, grid, SAMPLES, client=client, cache_dir=tmp_path)  # every point from the cache
    assert all(p.cached for p in again) and sum(p.factorizations for p in again) == 0


MOTIONS = ((None, ("net_velocity", "net_angular_velocity")),
           (None, ("stokes_net_velocity", "stokes_net_angular_velocity")),
           ("first_order", ("net_velocity_per_Re_p", "net_angular_velocity_per_Re_p")))
"""The net motions of a ``bem swim --json`` record (the part of the record that holds them, their
translation and rotation): finite Re_p, Re_p = 0, first order."""

AS_ALONE = 1e-9
"""A sweep's point against ``bem swim`` of it (issue 26 point 6), relative to the largest component
of the motion (translation and rotation together)."""


def assert_as_alone(point: dict, alone: dict) -> None:
    """The net motions of a sweep's point equal those of ``bem swim`` to AS_ALONE."""
    for part, names in MOTIONS:
        record, expected = (point, alone) if part is None else (point[part], alone[part])
        scale = max(np.abs(expected[name]).max() for name in names)
        for name in names:
            assert np.abs(np.subtract(record[name], expected[name])).max() <= AS_ALONE * scale, name


def test_a_sweep_without_a_cache_factors_once_and_sends_the_factor_to_every_worker(capsys) -> None:
    """Issue 26 point 2 without --cache: a 2 x 2 beta x eps sweep on a local cluster of 2 workers builds
    sphere a's factor once here and Dask sends it to both workers (none factors it again); every
    point equals ``bem swim`` of it."""
    code = main(["sweep", "--vary", "beta=1.5,3", "--vary", "eps=0.05,0.1", "--subdivisions", "1", "--samples",
                 str(SAMPLES), "--workers", "2", "--json", "--quiet"])
    out, err = capsys.readouterr()
    assert code == 0, err
    report = json.loads(out)
    assert report["factorizations"] == 1
    points = report["points"]
    assert [p["linear_solver"]["factorizations"] for p in points] == [0, 0, 0, 0]  # the workers received it
    assert len({w for p in points for w in p["workers"]}) == 2  # both workers solved points with it
    for point in points:
        beta, eps = point["parameters"]["beta"], point["parameters"]["eps"]
        code = main(["swim", "--subdivisions", "1", "--samples", str(SAMPLES), "--beta", str(beta), "--eps", str(eps),
                     "--workers", "1", "--json", "--quiet"])
        out, err = capsys.readouterr()
        assert code == 0, err
        alone = json.loads(out)
        assert alone["linear_solver"]["factorizations"] == 1
        assert_as_alone(point, alone)


def test_a_study_larger_than_dask_s_graph_warning_sends_its_points_without_it(client) -> None:
    """The swimmers travel in the sweep's graph (0.25 MB each at the default mesh): a 40-point study
    passed Dask's 10 MB threshold and `bem sweep` printed Dask's "Sending large graph" as a warning
    line.  Here the threshold stands at 1 kB, below two coarse points' graph."""
    import dask
    with dask.config.set({"distributed.admin.large-graph-warning-threshold": "1kB"}), \
            warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_points(build, GRID, SAMPLES, client=client)
    assert not [w for w in caught if "large graph" in str(w.message)]


def test_a_factor_damaged_in_transfer_is_refused_by_its_checksum(tmp_path) -> None:
    """A factor sent to another process (bem.stroke_solver.SentFactor) arrives as an aligned copy, and
    is used from memory (handed_factors) only if its checksum is the one sent with it; a damaged
    one is refused and the solve factors the surface itself."""
    sphere = build({"beta": 2.0}).parts[0].surface
    assert ensure_factor(sphere, tmp_path / "built")
    key = factor_key(sphere)
    sent = SentFactor.of(key, read_factor(tmp_path / "built", key))
    # as Dask's messages deliver it: at an odd byte offset
    raw = np.frombuffer(b"x" + sent.factor.lu.tobytes(), dtype=sent.factor.lu.dtype, offset=1)
    odd = raw.reshape(sent.factor.lu.shape)
    assert odd.ctypes.data % 8 != 0 and odd.flags.c_contiguous
    arrived = pickle.loads(pickle.dumps(replace(sent, factor=replace(sent.factor, lu=odd)), protocol=5))
    assert arrived.intact and arrived.factor.lu.ctypes.data % 8 == 0 and arrived.factor.lu.flags.c_contiguous
    with handed_factors([arrived]) as refused:
        assert refused == [] and not ensure_factor(sphere, tmp_path / "worker")  # nothing built, nothing written
        assert load_factor(str(tmp_path / "worker"), key) is arrived.factor
    assert not (tmp_path / "worker").exists()
    damaged = replace(sent.factor, lu=sent.factor.lu.copy())
    damaged.lu[0, 7, 3] *= 1 + 1e-12
    arrived = pickle.loads(pickle.dumps(replace(sent, factor=damaged)))
    assert not arrived.intact
    with pytest.warns(UserWarning, match="fails its checksum"), handed_factors([arrived]) as refused:
        assert refused == [key] and ensure_factor(sphere, tmp_path / "worker")  # factored here instead
        assert load_factor(str(tmp_path / "worker"), key) is not arrived.factor


def test_cli_on_a_dask_scheduler_with_two_workers(dask_cluster, reference, tmp_path, capsys) -> None:
    address, workers = dask_cluster
    csv, png = tmp_path / "sweep.csv", tmp_path / "sweep.png"
    code = main(["sweep", "--vary", "beta=1.5,2", "--subdivisions", "1", "--samples", str(SAMPLES),
                 "--scheduler", address, "--json", "--quiet", "--out", str(csv), "--plot", str(png)])
    out, err = capsys.readouterr()
    assert code == 0, err
    report = json.loads(out)
    assert report["scheduler"] == address and report["workers"] == workers and report["seconds"] > 0
    points = report["points"]
    assert [p["parameters"] for p in points] == [{"beta": b} for b in BETAS]
    assert sorted(w for p in points for w in p["workers"]) == workers  # one point on each worker
    for point in points:
        expected = reference[point["parameters"]["beta"]]
        assert point["net_velocity"][2] == pytest.approx(expected["net_velocity.z"], abs=SAME * SPEED)
        assert point["first_order"]["net_velocity_per_Re_p"][2] == pytest.approx(
            expected["first_order.net_velocity_per_Re_p.z"], abs=SAME * SPEED / expected["Re_p"])
        assert point["net_component"] == "Uz" and point["samples"] == SAMPLES and point["success"]
    pandas = pytest.importorskip("pandas")
    table = pandas.read_csv(csv)
    assert list(table.columns[:2]) == ["beta", "swimmer"] and len(table) == 2
    assert np.allclose(table["first_order.net_velocity_per_Re_p.z"], [reference[b]["first_order.net_velocity_per_Re_p.z"]
                                                             for b in BETAS],
                       rtol=0, atol=SAME * SPEED / reference[2.0]["Re_p"])
    assert png.read_bytes()[:8] == PNG_SIGNATURE
    assert not list(tmp_path.glob("tmp*"))


@pytest.mark.parametrize("argv, phrase", [
    (["--vary", "gamma=1,2"], "unknown parameter 'gamma'; two-spheres varies beta, eps"),
    (["--vary", "beta=1.5,"], "an empty value"),
    (["--vary", "beta="], "an empty value"),
    (["--vary", "beta=1:2"], "a range is START:STOP:N"),
    (["--vary", "beta=1:2:0"], "N = 0 must be >= 2"),
    (["--vary", "beta=1:two:3"], "'two' is not a number"),
    (["--vary", "beta"], "expected NAME=V1,V2,... or NAME=START:STOP:N"),
    (["--vary", "beta=-1,2"], "beta = -1 is outside its domain, (0, inf)"),
    (["--example", "rotator", "--vary", "theta0=30,95"], "theta0 = 95 is outside its domain, (0, 90) degrees"),
    (["--vary", "subdivisions=1.5"], "'1.5' is not a whole number"),
    (["--vary", "Re_p=0,1"], "Re_p = 0 must be positive"),
    (["--vary", "beta=1,2", "--beta", "2"], "--beta fixes beta too"),
    (["--vary", "beta=1,2", "--vary", "beta=3"], "beta is varied twice"),
    (["--vary", "Re_p=0.1,1", "--Re-p", "0.5"], "--Re-p fixes Re_p too"),
    (["--vary", "Re_p=0.1,1", "--density", "0.5"], "the density is fixed"),
    (["--vary", "beta=5", "--eps", "0.3"], "make the spheres touch"),
    (["--example", "scallop", "--vary", "theta0=15,20"],
     "gap 8.142 a lets the arms touch at theta0 - eps = 9.27 deg: give a gap above 10.42"),
    ([], "nothing to sweep"),
    (["--vary", "beta=2", "--scheduler", "tcp://127.0.0.1:1", "--workers", "2"], "are alternatives"),
    (["--vary", "beta=2", "--plot", "x.nope"], "--plot x.nope: unsupported extension '.nope'"),
    (["--vary", "beta=2", "--out", "missing/x.csv"], "--out missing/x.csv: folder 'missing' does not exist"),
])
def test_bad_input_one_line_exit_2(argv, phrase, capsys) -> None:
    code = main(["sweep", "--samples", "8", *argv])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.startswith("bem sweep: error: ") and err.count("\n") == 1 and phrase in err, err


def test_a_point_whose_stroke_its_samples_do_not_resolve_is_refused_before_any_is_sent(capsys, monkeypatch) -> None:
    """Each point's stroke is checked in the calling process: 4 samples of the deforming sphere used to
    reach a worker, whose refusal came back as a traceback with exit 1."""
    import bem.sweeps
    monkeypatch.setattr(bem.sweeps, "run_points", lambda *a, **k: pytest.fail("a point was sent"))
    code = main(["sweep", "--example", "deforming-sphere", "--subdivisions", "1", "--vary", "eps=0.1,0.2",
                 "--samples", "4", "--workers", "1"])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert err.startswith("bem sweep: error: the point eps = 0.1: 4 samples do not resolve the stroke"), err


def test_a_mesh_spec_has_no_re_p_to_vary(tmp_path, capsys) -> None:
    """A mesh of rigid bodies has no stroke: its Re_p is not defined, so a sweep of it is refused
    (it used to set a density from the sampling's omega)."""
    import meshes
    from bem.mesh_io import write
    write(meshes.sphere(1.0, 1), str(tmp_path / "ball.vtu"))
    spec = tmp_path / "ball.toml"
    spec.write_text('mesh = "ball.vtu"\ndensity = 1.0\n')
    code = main(["sweep", str(spec), "--vary", "Re_p=1,2"])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and err.count("\n") == 1 and "has no stroke" in err, err


def test_a_theta0_sweep_keeps_the_scallop_gap_unless_it_is_varied() -> None:
    """The README's grid (theta0 = 20:40:5, lambda = 6, 10): every point at the default gap 8.14 a
    (each near arm tip 4.07 a from the hinge, to the mesh's round-off), named in the swimmer; once
    the default followed theta0 (10.2 a at 20 deg, 3.3 a at 40 deg).  ``--vary gap`` varies it."""
    import argparse

    from bem.sweeps import grid_points
    from cli import sweep as sweep_command
    from cli.spec import build_swimmer
    from validation.presets import SCALLOP_GAP
    parser = argparse.ArgumentParser(prog="bem")
    sweep_command.add_parser(parser.add_subparsers(dest="command", required=True))

    def tips(*vary: str) -> list[tuple[str, float]]:
        args = parser.parse_args(["sweep", "--example", "scallop", "--elements-per-arm", "60", *vary])
        base = sweep_command.swim_spec(args)
        grid = sweep_command.parse_grid(args.vary, base)
        out = []
        for point in grid_points(grid):
            spec = sweep_command.spec_at(base, point)
            swimmer, _ = build_swimmer(spec)
            arm = swimmer.parts[0].surface.nodes
            out.append((spec.name, float(np.linalg.norm(arm, axis=1).min())))
        return out

    readme = tips("--vary", "theta0=20:40:5", "--vary", "lambda=6,10")
    assert len(readme) == 10
    for name, tip in readme:
        assert f"gap = {SCALLOP_GAP:.6g}" in name and abs(tip - SCALLOP_GAP / 2) < 1e-9
    varied = tips("--vary", "gap=6.5,10", "--theta0", "30")
    assert [round(2 * tip, 9) for _, tip in varied] == [6.5, 10.0]
    assert "gap = 6.5" in varied[0][0] and "theta0 = 30" in varied[0][0]


def test_unreachable_scheduler(capsys) -> None:
    (port,) = _free_ports(1)
    start = time.monotonic()
    code = main(["sweep", "--vary", "beta=2", "--subdivisions", "1", "--scheduler", f"tcp://127.0.0.1:{port}"])
    _, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1 and "no Dask scheduler answers there" in err
    assert "dask scheduler" in err and "dask worker" in err
    assert time.monotonic() - start < 60


def test_swim_spreads_its_solves_over_a_dask_cluster(dask_cluster, reference, capsys) -> None:
    address, _ = dask_cluster
    code = main(["swim", "--subdivisions", "1", "--samples", str(SAMPLES), "--scheduler", address, "--json",
                 "--quiet"])
    out, err = capsys.readouterr()
    assert code == 0, err
    record = json.loads(out)
    assert record["distinct_shapes"] == 5
    assert record["net_velocity"][2] == pytest.approx(reference[2.0]["net_velocity.z"], abs=SAME * SPEED)
    assert record["first_order"]["net_velocity_per_Re_p"][2] == pytest.approx(
        reference[2.0]["first_order.net_velocity_per_Re_p.z"], abs=SAME * SPEED / reference[2.0]["Re_p"])
