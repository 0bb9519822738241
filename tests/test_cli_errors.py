"""Every input a user can give wrong is refused before any work: one line naming the option or file,
the defect and the fix, exit 2, no traceback, nothing written (issue: nothing silently wrong).

Each case runs the real command (``cli.main.main``) on a fresh folder and checks the one stderr line,
the exit code and that the folder holds only what the test put there.
"""
from __future__ import annotations

import json
import os
import stat

import numpy as np
import pytest

import meshes
from bem.mesh_io import write
from bem.timeseries import read_frames, swimmer_from_frames
from bem.mesh_io import MeshError
from cli import main as cli_main

SWIM = ("swim", "--subdivisions", "1", "--samples", "8", "--workers", "1", "--quiet")


def refused(capsys, tmp_path, argv, phrase: str) -> str:
    """Run ``bem argv`` in tmp_path; assert exit 2, one line with ``phrase``, nothing new in the folder."""
    before = sorted(os.listdir(tmp_path))
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        code = cli_main.main(list(argv))
    finally:
        os.chdir(cwd)
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and phrase in lines[0], err
    assert "Traceback" not in err and out == ""
    assert sorted(os.listdir(tmp_path)) == before
    return lines[0]


@pytest.mark.parametrize("center", [("nan", "0", "0"), ("inf", "0", "0"), ("1e300", "0", "0")])
def test_absurd_center(capsys, tmp_path, center) -> None:
    refused(capsys, tmp_path, ["resistance", "--center", *center, "--out", "t.vtu"], "--center")


@pytest.mark.parametrize("argv, phrase", [
    (["resistance", "--out", "missing/t.vtu"], "--out missing/t.vtu: folder 'missing' does not exist"),
    (["resistance", "--out", "t.VTU"], "--out t.VTU: unsupported extension '.VTU': write it as t.vtu"),
    (["resistance", "--out", "t.txt"], "--out t.txt: unsupported extension '.txt': end it in .vtu"),
    (["resistance", "--out", "sub"], "--out sub: is a folder"),
    (["mesh", "sphere", "-o", "missing/s.vtu"], "-o missing/s.vtu: folder 'missing' does not exist"),
    (["mesh", "sphere", "-o", "s.STL"], "-o s.STL: unsupported extension '.STL': write it as s.stl"),
    ([*SWIM, "--out", "m.CSV"], "--out m.CSV: unsupported extension '.CSV': write it as m.csv"),
    ([*SWIM, "--plot", "sub"], "--plot sub: is a folder"),
    ([*SWIM, "--plot", "missing/m.png"], "--plot missing/m.png: folder 'missing' does not exist"),
    ([*SWIM, "--cache", "file.txt"], "--cache file.txt: is a file, not a folder"),
    ([*SWIM, "--cache", "missing/deeper"], "--cache missing/deeper: folder 'missing' does not exist"),
    (["validate", "rigid", "--out", "file.txt"], "--out file.txt: is a file, not a folder"),
])
def test_bad_output_paths(capsys, tmp_path, argv, phrase) -> None:
    (tmp_path / "sub").mkdir()
    (tmp_path / "file.txt").write_text("x")
    refused(capsys, tmp_path, argv, phrase)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_folder(capsys, tmp_path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(stat.S_IRUSR | stat.S_IXUSR)
    try:
        refused(capsys, tmp_path, ["resistance", "--out", "locked/t.vtu"], "is not writable")
    finally:
        locked.chmod(stat.S_IRWXU)


def test_resolution_too_large_for_memory_refused_before_meshing(capsys, tmp_path) -> None:
    """12 subdivisions: 2 x 20 x 4^12 = 6.7e8 elements; refused at once (meshing would take hours)."""
    line = refused(capsys, tmp_path, ["swim", "--subdivisions", "12"], "GiB")
    assert "coarser mesh" in line


def test_samples_too_large_for_memory(capsys, tmp_path) -> None:
    refused(capsys, tmp_path, ["swim", "--subdivisions", "3", "--samples", "100000000"], "at most about")


def test_samples_that_miss_the_stroke_are_refused_before_any_solve(capsys, tmp_path, monkeypatch) -> None:
    """The deforming sphere's shape velocity ~ sin 2 omega t is zero at all of K = 4 samples: solved,
    the period looked like a body at rest (a slope from the centroid's interpolation alone, and a
    finite-Re_p run that resolved rounding noise for hours).  Refused before any towed solve."""
    from bem import sampling
    monkeypatch.setattr(sampling, "solve_shapes", lambda *a, **k: pytest.fail("solved a stroke the samples miss"))
    line = refused(capsys, tmp_path, ["swim", "--example", "deforming-sphere", "--subdivisions", "1",
                                      "--samples", "4", "--workers", "1", "--quiet"],
                   "4 samples do not resolve the stroke")
    assert "100%" in line and "at least 8" in line


def test_stroke_interpolation_error_is_spectral() -> None:
    """The check itself: the deforming sphere's error falls with K (measured 1.0, 1.6e-2, 4.5e-8,
    5e-12 at K = 4, 8, 16, 32); a rigid two-sphere stroke, one harmonic, is exact at K = 4."""
    from bem.sampling import sample_times, stroke_interpolation_error
    from validation.paper_swimmers import deforming_sphere, two_spheres

    def error(swimmer, k):
        return stroke_interpolation_error(swimmer, [swimmer.configuration(float(t))
                                                    for t in sample_times(swimmer.period, k)])
    sphere = deforming_sphere(0.1, 0.01, subdivisions=1).swimmer
    errors = [error(sphere, k) for k in (4, 8, 16, 32)]
    assert errors[0] > 0.9 and 1e-3 < errors[1] < 0.1 and errors[2] < 1e-6 and errors[3] < 1e-10
    assert error(two_spheres(subdivisions=1).swimmer, 4) < 1e-10


def test_spec_that_is_not_text(capsys, tmp_path) -> None:
    (tmp_path / "binary.toml").write_bytes(bytes(range(256)) * 4)
    refused(capsys, tmp_path, ["swim", "binary.toml"], "binary.toml: not a text file")


# --------------------------------------------------------------------------- time series

def frames_of(tmp_path, positions, name="f"):
    """Write one sphere per frame at the given centres; return the glob pattern."""
    for k, p in enumerate(positions):
        write(meshes.sphere(1.0, 1, center=tuple(p)), str(tmp_path / f"{name}_{k:02d}.vtu"))
    return str(tmp_path / f"{name}_*.vtu")


def test_frames_that_drift_are_refused(tmp_path) -> None:
    """A sphere moving steadily along x: the last frame is far from the first (drift, not a period)."""
    pattern = frames_of(tmp_path, [(0.1 * k, 0, 0) for k in range(8)])
    with pytest.raises(MeshError, match="does not lead back to the first frame"):
        swimmer_from_frames(read_frames(pattern), 2 * np.pi, 1.0)


def test_frames_with_the_first_repeated_at_the_end_are_refused(tmp_path) -> None:
    pattern = frames_of(tmp_path, [(0.1 * np.sin(2 * np.pi * k / 8), 0, 0) for k in range(8)] + [(0, 0, 0)])
    with pytest.raises(MeshError, match="repeats the first frame"):
        swimmer_from_frames(read_frames(pattern), 2 * np.pi, 1.0)


def test_periodic_frames_pass(tmp_path) -> None:
    pattern = frames_of(tmp_path, [(0.1 * np.sin(2 * np.pi * k / 8), 0, 0) for k in range(8)])
    assert len(swimmer_from_frames(read_frames(pattern), 2 * np.pi, 1.0).parts) == 1


def test_glob_matching_nothing_and_missing_folder(tmp_path) -> None:
    with pytest.raises(MeshError, match="matches no file"):
        read_frames(str(tmp_path / "none_*.vtu"))
    with pytest.raises(MeshError, match="no such folder or file"):
        read_frames(str(tmp_path / "frames"))


def test_stroke_that_brings_bodies_together_is_refused() -> None:
    """Two spheres whose prescribed stroke makes them cross at t = T/4: refused with the time named."""
    from bem.sampling import sample_period
    from bem.swimmer import RigidPart, Swimmer
    sphere = meshes.sphere(1.0, 1)
    parts = (RigidPart(sphere, lambda t: (np.eye(3), np.array([0.0, 0.0, 1.5 + 1.0 * np.cos(t)]))),
             RigidPart(sphere, lambda t: (np.eye(3), np.array([0.0, 0.0, -1.5 - 1.0 * np.cos(t)]))))
    with pytest.raises(MeshError, match=r"the swimmer at t = 2\.35619 \(sample 3\): bodies 0 and 1 intersect"):
        sample_period(Swimmer(parts, 2 * np.pi, 1.0), 8, workers=1)


# --------------------------------------------------------------------------- resource guards (issue 23, point 6)
# Each job is estimated against the memory and the disk before any work: the refusals below come at
# once whatever the machine (the available memory and disk are set), and leave the folder as it was.

GIB = 2 ** 30


@pytest.fixture
def eight_gib(monkeypatch):
    """A machine with 8 GiB of memory available and 1 TiB of disk free."""
    from bem import linalg
    monkeypatch.setattr(linalg, "available_memory", lambda: 8 * GIB)
    monkeypatch.setattr(linalg, "available_disk", lambda folder: 1024 * GIB)
    return monkeypatch


def test_mesh_too_large_for_memory_is_refused_before_meshing(capsys, tmp_path, eight_gib) -> None:
    """20 x 4^10 = 2.1e7 elements at 1 kB each: 19.5 GiB against 8; it used to end in a MemoryError traceback."""
    line = refused(capsys, tmp_path, ["mesh", "sphere", "--subdivisions", "10", "--flat", "-o", "s.stl"],
                   "subdivisions = 10: 20971520 elements need about 19.5 GiB of memory but 8 GiB are available")
    assert "use at most subdivisions = 8" in line  # 4 GiB (half of 8) / 1 kB = 4.3e6 elements: 1.3e6 at level 8
    refused(capsys, tmp_path, ["mesh", "ellipsoid", "--elements", "100000000", "-o", "e.vtu"],
            "elements = 100000000: 100000000 elements need about 279 GiB")


def test_mesh_file_too_large_for_the_disk(capsys, tmp_path, eight_gib) -> None:
    from bem import linalg
    eight_gib.setattr(linalg, "available_disk", lambda folder: 100_000)  # 1280 elements x 120 B > 0.9 x 100 kB
    refused(capsys, tmp_path, ["mesh", "sphere", "-o", "s.vtu"],
            "1280 elements for 's.vtu' would write about 0.000143 GiB but 9.31e-05 GiB are free")


def test_frames_too_large_for_the_disk_are_refused_before_any_frame(capsys, tmp_path, eight_gib) -> None:
    """A million frames of the 160-element two spheres: 19 GB; it used to write them until the disk filled."""
    from bem import linalg, timeseries
    from bem.formats import BYTES_PER_ELEMENT
    eight_gib.setattr(linalg, "available_disk", lambda folder: 10 * GIB)
    eight_gib.setattr(timeseries, "write", lambda *a: pytest.fail("wrote a frame"))
    line = refused(capsys, tmp_path, ["frames", "--example", "two-spheres", "--subdivisions", "1", "--frames",
                                      "1000000", "-o", "out", "--quiet"],
                   "1000000 frames of 160 elements would write about 17.9 GiB but 10 GiB are free")
    fit = int(0.9 * 10 * GIB / (1e6 * 160 * BYTES_PER_ELEMENT[".vtu"]) * 1e6)
    assert "'out'" in line and f"write at most about {fit} frames" in line


def test_sweep_too_large_for_memory_is_refused_before_its_values_are_made(capsys, tmp_path, eight_gib) -> None:
    """1e8 points: it used to build them all (21 GB resident) until the OOM killer came."""
    import cli.spec
    from cli.sweep import SWEEP_BYTES_PER_ELEMENT, SWEEP_BYTES_PER_POINT
    eight_gib.setattr(cli.spec, "build_swimmer", lambda spec: pytest.fail("built a point"))
    line = refused(capsys, tmp_path, ["sweep", "--example", "scallop", "--vary", "eps=0.1:0.2:100000000"],
                   "--vary eps=0.1:0.2:100000000: 100000000 points of 2400 elements need about")
    fit = int(4 * GIB / (1e8 * (SWEEP_BYTES_PER_ELEMENT * 2400 + SWEEP_BYTES_PER_POINT)) * 1e8)
    assert f"but 8 GiB are available: vary fewer values (at most about {fit} points)" in line
    refused(capsys, tmp_path, ["sweep", "--example", "two-spheres", "--vary", "subdivisions=1,2,7",
                               "--vary", "eps=0.1:0.2:10"], "30 points of 655360 elements")  # the finest mesh


def test_sweep_csv_too_large_for_the_disk(capsys, tmp_path, eight_gib) -> None:
    from bem import linalg
    eight_gib.setattr(linalg, "available_disk", lambda folder: 1_000_000)
    refused(capsys, tmp_path, ["sweep", "--example", "two-spheres", "--subdivisions", "1", "--vary",
                               "eps=0.1:0.2:1000", "--out", "s.csv"], "1000 points of 160 elements would write about")


def test_resistance_tractions_too_large_for_the_disk_refused_before_the_solve(capsys, tmp_path, eight_gib) -> None:
    from bem import linalg
    eight_gib.setattr(linalg, "available_disk", lambda folder: 100_000)  # 1280 x (120 + 18 x 8) B = 338 kB
    eight_gib.setattr("bem.towed.solve_towed", lambda *a, **k: pytest.fail("solved despite a full disk"))
    refused(capsys, tmp_path, ["resistance", "--out", "t.vtu"],
            "1280 elements with 18 values each for 't.vtu' would write about 0.000315 GiB")


def test_flow_grid_too_large_for_the_disk(capsys, tmp_path, eight_gib) -> None:
    from bem import linalg
    eight_gib.setattr(linalg, "available_disk", lambda folder: 1_000_000)  # 100^3 points x 160 B = 160 MB
    refused(capsys, tmp_path, ["flow", "--velocity", "1", "0", "0", "0", "0", "0", "--box", "-2", "2", "-2", "2",
                               "-2", "2", "--resolution", "100", "--out", "f.vtu"],
            "1000000 field points would write about 0.149 GiB")


def test_check_fits_uses_what_is_available(monkeypatch) -> None:
    """The one estimate: memory against half the available, disk against 90 % of the free space."""
    from bem import failures, linalg
    monkeypatch.setattr(linalg, "available_memory", lambda: 1000)
    monkeypatch.setattr(linalg, "available_disk", lambda folder: 1000)
    linalg.check_fits("jobs", 500, lambda f: "x", disk=900, folder=".")
    with pytest.raises(failures.ProblemTooLarge, match="jobs need about .* of memory .*: at most 0.5"):
        linalg.check_fits("jobs", 1000, lambda f: f"at most {f:g}")
    with pytest.raises(failures.ProblemTooLarge, match="jobs would write about .* free on the file system of '.': "
                                                       "at most 0.9, or write elsewhere"):
        linalg.check_fits("jobs", 0, lambda f: f"at most {f:g}", disk=1000, folder=".")


def test_disk_of_a_folder_not_made_yet_is_that_of_its_parent(tmp_path) -> None:
    import shutil
    from bem import linalg
    assert abs(linalg.available_disk(tmp_path / "new" / "deeper") - shutil.disk_usage(tmp_path).free) < GIB


# --------------------------------------------------------------------------- full device (issue 23, point 6)

def bem_command(argv: list[str], cwd, stdout) -> "subprocess.CompletedProcess":
    import subprocess
    import sys
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = {**os.environ, "PYTHONPATH": root + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-c", "import sys; from cli.main import main; sys.exit(main())", *argv],
                          cwd=cwd, stdout=stdout, stderr=subprocess.PIPE, text=True, env=env, timeout=300)


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
@pytest.mark.parametrize("json_flag", [(), ("--json",)])
def test_standard_output_on_a_full_device(tmp_path, json_flag) -> None:
    """``> /dev/full`` used to end in an OSError traceback (and exit 120 from the interpreter's flush)."""
    with open("/dev/full", "w") as full:
        done = bem_command(["mesh", "sphere", "--subdivisions", "0", "-o", "s.vtu", *json_flag], tmp_path, full)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 1, done.stderr
    assert lines == ["bem mesh: failed: could not write the standard output: No space left on device"]


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
@pytest.mark.parametrize("argv", [["--help"], ["resistance", "--help"], ["--version"]])
def test_help_on_a_full_device(tmp_path, argv) -> None:
    """argparse drops the OSError of its own help and version text: ``bem --help > /dev/full`` ended with exit 0."""
    with open("/dev/full", "w") as full:
        done = bem_command(argv, tmp_path, full)
    assert done.returncode == 1, done.stderr
    assert done.stderr.strip().splitlines() == ["bem: failed: could not write the standard output: No space left on device"]


def test_output_file_on_a_full_device(capsys, tmp_path, monkeypatch) -> None:
    """A device that fills during the write (ENOSPC, which names no file): one line naming the file, exit 1,
    no partial file and no temporary left."""
    import errno

    import meshio

    def fills(path, *args, **kwargs):
        with open(path, "wb") as f:
            f.write(b"partial")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(meshio, "write", fills)
    monkeypatch.chdir(tmp_path)
    for argv in (["mesh", "sphere", "--subdivisions", "0", "-o", "s.vtu"],
                 ["frames", "--example", "two-spheres", "--subdivisions", "0", "--frames", "4", "--quiet", "-o",
                  "out"]):
        code = cli_main.main(argv)
        out, err = capsys.readouterr()
        assert code == 1 and "Traceback" not in err, err
        assert err.strip().splitlines()[-1].startswith(f"bem {argv[0]}: failed: could not write '")
        assert err.strip().endswith("': No space left on device")
        assert os.listdir(tmp_path) == []
        assert f"'{argv[-1] if argv[0] == 'mesh' else 'out/frame_000.vtu'}'" in err


# --------------------------------------------------------------------------- JSON (issue 23, point 6)

def test_json_has_no_bare_nan_or_infinity() -> None:
    """Standard JSON has no NaN or Infinity: a value that is not finite is written as null."""
    from cli.records import json_text

    def strict(constant):
        raise AssertionError(f"bare {constant} in the JSON")
    text = json_text({"a": float("nan"), "b": [1.0, float("inf"), {"c": -float("inf")}], "d": (2.5, None)})
    assert json.loads(text, parse_constant=strict) == {"a": None, "b": [1.0, None, {"c": None}], "d": [2.5, None]}


def test_every_command_writes_json_through_one_function() -> None:
    """``cli.records.json_text`` is the one place JSON is made: no command calls json.dumps itself."""
    import glob
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    users = [path for path in glob.glob(os.path.join(root, "cli", "*.py"))
             if "json.dumps" in open(path).read() and not path.endswith("records.py")]
    assert users == []
class _NotDask:
    """A TCP server on 127.0.0.1 that is not a Dask scheduler: an HTTP server (it waits for a request
    line: Dask's client, waiting for a handshake, hung) or a service that greets first (Dask read its
    first 8 bytes as a length and tried to allocate 3 EiB)."""

    def __init__(self, kind: str) -> None:
        import socketserver
        import threading
        from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

        class Greeter(socketserver.BaseRequestHandler):
            def handle(self) -> None:
                self.request.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
                self.request.recv(1024)

        class Quiet(BaseHTTPRequestHandler):
            def log_message(self, *args) -> None:
                pass

        self.server = (ThreadingHTTPServer(("127.0.0.1", 0), Quiet) if kind == "http"
                       else socketserver.ThreadingTCPServer(("127.0.0.1", 0), Greeter))
        self.server.daemon_threads = True
        self.address = f"tcp://127.0.0.1:{self.server.server_address[1]}"
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


@pytest.mark.parametrize("command", ["swim", "sweep"])
@pytest.mark.parametrize("kind", ["http", "greeting"])
def test_a_port_that_is_not_a_dask_scheduler_is_refused_in_seconds(capsys, tmp_path, kind, command) -> None:
    """Refused before any work, within cli.swim.HANDSHAKE_SECONDS (+ 1 s for a loaded machine)."""
    import time

    import bem.sweeps  # noqa: F401  (the commands' imports before the clock starts)
    import bem.swimming  # noqa: F401
    import distributed.comm  # noqa: F401

    from cli.swim import HANDSHAKE_SECONDS
    server = _NotDask(kind)
    argv = [*SWIM[:-3], "--scheduler", server.address] if command == "swim" else \
        ["sweep", "--subdivisions", "1", "--samples", "8", "--vary", "beta=2,3", "--scheduler", server.address]
    try:
        start = time.monotonic()
        line = refused(capsys, tmp_path, argv, f"--scheduler {server.address}: something answers there but not "
                       "as a Dask scheduler")
        seconds = time.monotonic() - start
    finally:
        server.close()
    assert seconds < HANDSHAKE_SECONDS + 1.5, seconds
    assert ("no Dask handshake" if kind == "http" else "its reply is not a Dask message") in line


def test_system_failures_are_one_line_that_names_the_file(capsys, tmp_path, monkeypatch) -> None:
    """An OSError or a MemoryError no estimate foresaw: one line, exit 1, no traceback; a read-only device names
    the file it could not write, an error of another kind is named as it is."""
    import errno
    import meshes as generators
    monkeypatch.chdir(tmp_path)
    for failure, line in ((OSError(errno.EROFS, os.strerror(errno.EROFS), "s.vtu"),
                           "bem mesh: failed: could not write 's.vtu': Read-only file system"),
                          (OSError(errno.EIO, os.strerror(errno.EIO), "s.vtu"), "bem mesh: failed: 's.vtu': "),
                          (TimeoutError("timed out"), "bem mesh: failed: timed out"),
                          (MemoryError(), "bem mesh: failed: ran out of memory: give a smaller problem")):
        def fails(*args, failure=failure, **kwargs):
            raise failure
        monkeypatch.setattr(generators, "sphere", fails)
        assert cli_main.main(["mesh", "sphere", "-o", "s.vtu"]) == 1
        out, err = capsys.readouterr()
        assert out == "" and len(err.strip().splitlines()) == 1 and err.startswith(line), err


@pytest.mark.parametrize("shape, options", [
    ("sphere", {"subdivisions": 1}), ("ellipsoid", {"elements": 100}), ("capsule", {"elements": 100}),
    ("two-spheres", {"subdivisions": 1}), ("two-spheres-circle", {"subdivisions": 1}),
    ("scallop", {"elements": 100}), ("legendre-sphere", {"subdivisions": 1}), ("sphere", {})])
def test_mesh_size_known_before_meshing(shape, options) -> None:
    """``bem mesh`` checks its file against the disk before it meshes, from the count the mesh will have."""
    from cli.mesh import _OPTIONS, _build, _elements
    given = {k: options.get(k) for k in _OPTIONS[shape]}
    assert _elements(shape, given) == _build(shape, {**given, "flat": True}).n_elements
