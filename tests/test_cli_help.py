"""`bem --help` and every `bem COMMAND --help` answer without loading the solver (issue 11, point 4).

The time itself depends on the machine and its load (``benchmarks/cli_help.py``
measures it against a bare interpreter start); what makes it short is that
building the parser and printing any help loads none of the heavy libraries.
This is checked in a fresh interpreter, as a user's shell starts one.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("scipy", "matplotlib", "trimesh", "meshio", "distributed", "dask", "numba", "tqdm", "psutil", "h5py",
         "pandas", "pyvista")
PROBE = f"""
import contextlib, io, json, sys
from cli.main import build_parser
helps = {{}}
for argv in ([], *[[c] for c in build_parser()._subparsers._group_actions[0].choices]):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        try:
            build_parser().parse_args([*argv, "--help"])
        except SystemExit as stop:
            code = stop.code
    helps[" ".join(argv)] = (code, out.getvalue())
loaded = sorted({{n.split(".")[0] for n in sys.modules}} & set({HEAVY!r}))
print(json.dumps({{"helps": helps, "loaded": loaded}}))
"""


def test_help_loads_no_heavy_library() -> None:
    run = subprocess.run([sys.executable, "-c", PROBE], cwd=ROOT, capture_output=True, text=True, check=True)
    report = json.loads(run.stdout)
    assert set(report["helps"]) == {"", "swim", "sweep", "resistance", "flow", "validate", "mesh", "frames"}
    for command, (code, text) in report["helps"].items():
        assert code == 0 and text.startswith("usage: bem"), command
    assert report["loaded"] == [], report["loaded"]
