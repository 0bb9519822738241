"""Finished swims on disk: a sweep started again reads its finished points instead of running them.

:func:`swim_key` names the result of :func:`bem.swimming.swim` by everything it
depends on, computed here from the built swimmer (not from how it was
described): a sha256 over, at each of the K sample times,

* the configuration: node coordinates, connectivity, body and part of each
  component, the shape velocity of every node, each rigid part's pose and
  velocity (``Rot``, ``d``, ``omega``, ``d_dot``);
* when a part slips, the deformational velocity ``u'`` (shape velocity
  plus tangential slip) at the quadrature points the thrust integrates
  (:func:`bem.sampling.deformation_velocity`), so that a slip function is
  keyed by what it does (without slip ``u'`` follows from the node
  velocities);

plus each rigid part's reference surface (the recycled solver factors it),
the swimmer's period, density, fluid density (when not zero), viscosity, reference length and Re_p, free
directions and gravity, K, the solver, the most periods of the finite-Re_p
run, the quadrature and linear-solver settings of the towed solves
(:func:`bem.batch.solver_settings`), the tolerances that decide when two
samples are one shape, and :data:`SWIM_FORMAT`.  Arrays enter
with their dtype, shape and exact bytes: two swimmers share a key only if
they are the same swimmer, sampled the same way, to the last bit.

Entries are ``swim-<key>.npz`` files in the cache folder of the towed solves
(:mod:`bem.batch`), written atomically (:func:`bem.atomic.atomic_path`).
Format: the :class:`bem.swimming.SwimResult` as numpy arrays plus a JSON
manifest of its nested dataclasses (type names from a fixed list, scalars,
strings, and the names of the arrays), the key, the address of the worker
that computed it, and a sha256 of all of it.  It is read back with
``allow_pickle=False`` and rebuilt through the dataclasses' own
constructors, so an entry can hold nothing but numbers and strings: unlike
a pickle, a file from elsewhere cannot run code.  An entry that fails its
checks (unreadable, checksum, another format or key, does not rebuild) is
named in a warning, and the point is computed again and the entry replaced.

Bump :data:`SWIM_FORMAT` when the sampling or the dynamics change what they
compute: the key cannot see the code.

Written by hand because no library stores a tree of frozen dataclasses of
numpy arrays without pickling it.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import warnings
from pathlib import Path

import numpy as np

from bem.atomic import atomic_path
from bem.batch import KEY_DIGITS, solver_settings
from bem.dynamics import FirstOrderResult, MotionResult, PeriodSamples
from bem.sampling import SAME_SHAPE, SampledSwimmer, SampleRecord, deformation_velocity, sample_times
from bem.stroke_solver import DEFORMING_ITERATIONS
from bem.swimming import PERIODS, SOLVER, SwimResult
from bem.swimmer import RigidPart, Swimmer

SWIM_FORMAT = 6
"""Version of the swim entries' key, layout and numbers; entries of other versions are never read
(4: the kernels' tie margin, :data:`bem.kernels.TIE`; 5: the result's ``slope_sampling_error``; 6: its
``length``, ``density`` and ``viscosity``)."""

_TYPES = {cls.__name__: cls for cls in (SwimResult, SampledSwimmer, SampleRecord, PeriodSamples,
                                        MotionResult, FirstOrderResult)}
"""The dataclasses an entry may name, and nothing else."""


def swim_key(swimmer: Swimmer, samples: int, solver: str = SOLVER, periods: int = PERIODS) -> str:
    """sha256 (hex) of everything ``swim(swimmer, samples, solver=solver, periods=periods)`` depends on
    (see the module docstring); evaluates the swimmer's configuration at the K sample times."""
    h = hashlib.sha256(f"swim format {SWIM_FORMAT}; samples {int(samples)}; solver {solver}; periods "
                       f"{int(periods)}; {solver_settings(solver)}; deforming iterations "
                       f"{DEFORMING_ITERATIONS}; same shape {SAME_SHAPE!r}, key digits {KEY_DIGITS}".encode())

    def add(name: str, value) -> None:
        _hash_array(h, name, value)

    for name in ("period", "density", "viscosity", "reference_length", "re_p"):
        add(name, np.float64(getattr(swimmer, name)))
    if swimmer.fluid_density:  # absent when zero: a key changes only where the fluid density is set
        add("fluid_density", np.float64(swimmer.fluid_density))
    add("free", swimmer.free)
    add("gravity", swimmer.gravity)
    for k, part in enumerate(swimmer.parts):
        if isinstance(part, RigidPart):
            add(f"part {k} rigid reference nodes", part.surface.nodes)
            add(f"part {k} rigid reference elements", part.surface.elements)
            add(f"part {k} rigid reference body", part.surface.body)
        else:
            add(f"part {k} deforming body", part.body)
    slips = any(part.slip is not None for part in swimmer.parts)
    for i, t in enumerate(sample_times(swimmer.period, samples)):
        c = swimmer.configuration(float(t))
        add(f"sample {i} nodes", c.surface.nodes)
        add(f"sample {i} elements", c.surface.elements)
        add(f"sample {i} body", c.surface.body)
        add(f"sample {i} part of body", c.part_of_body)
        add(f"sample {i} node velocity", c.node_velocity)
        for k, (part, rigid) in enumerate(zip(swimmer.parts, c.rigid_velocity)):
            if rigid is not None:
                add(f"sample {i} part {k} rotation", part.pose(float(t))[0])
                for name, value in zip(("omega", "d_dot", "d"), rigid):
                    add(f"sample {i} part {k} {name}", value)
        if slips:  # without slip, u' is the node velocities' interpolation, already in the key
            add(f"sample {i} deformation velocity", deformation_velocity(swimmer, c, float(t)))
    return h.hexdigest()


def entry_path(cache_dir: str | Path, key: str) -> Path:
    """The file of the swim entry ``key`` in ``cache_dir``."""
    return Path(cache_dir) / f"swim-{key}.npz"


def read_swim(cache_dir: str | Path, key: str) -> tuple[SwimResult, str] | None:
    """The stored result of ``key`` and the address of the worker that computed it; None if there is
    no entry, or if it fails its checks (then a warning names the file: it will be replaced)."""
    path = entry_path(cache_dir, key)
    if not path.exists():
        return None
    try:
        return _read(path, key)
    except ValueError as corrupt:
        warnings.warn(f"cache entry {path} is corrupt ({corrupt}): recomputing and replacing it", stacklevel=2)
        return None


def write_swim(cache_dir: str | Path, key: str, result: SwimResult, worker: str) -> Path:
    """Store ``result`` (computed by ``worker``) as the entry ``key``, atomically; returns its path."""
    arrays: dict[str, np.ndarray] = {}
    manifest = json.dumps({"format": SWIM_FORMAT, "key": key, "worker": str(worker),
                           "result": _encode(result, arrays)})
    path = entry_path(cache_dir, key)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as temporary:
        np.savez(temporary, manifest=np.array(manifest), checksum=np.array(_checksum(manifest, arrays)), **arrays)
    return path


def _hash_array(h, name: str, value) -> None:
    """Feed ``value`` to the hash ``h`` under ``name``, with its dtype and shape (so no two differ alike)."""
    array = np.ascontiguousarray(value)
    h.update(f"; {name} {array.dtype.str} {array.shape}: ".encode())
    h.update(array.tobytes())


def _checksum(manifest: str, arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256(manifest.encode())
    for name in sorted(arrays):
        _hash_array(h, name, arrays[name])
    return h.hexdigest()


def _encode(value, arrays: dict[str, np.ndarray]):
    """``value`` as JSON: dataclasses of :data:`_TYPES` by type and fields, arrays by name (into
    ``arrays``), tuples as lists, numbers, strings and None as themselves."""
    if dataclasses.is_dataclass(value) and type(value).__name__ in _TYPES:
        return {"type": type(value).__name__,
                "fields": {f.name: _encode(getattr(value, f.name), arrays) for f in dataclasses.fields(value)}}
    if isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            raise TypeError("an array of Python objects cannot be stored")
        name = f"array{len(arrays)}"
        arrays[name] = value
        return {"array": name}
    if isinstance(value, tuple):
        return {"tuple": [_encode(item, arrays) for item in value]}
    if isinstance(value, np.generic):
        value = value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"cannot store a {type(value).__name__} in a swim entry")


def _decode(node, arrays: dict[str, np.ndarray]):
    if not isinstance(node, dict):
        return node
    if "array" in node:
        return arrays[node["array"]]
    if "tuple" in node:
        return tuple(_decode(item, arrays) for item in node["tuple"])
    cls = _TYPES[node["type"]]
    return cls(**{name: _decode(item, arrays) for name, item in node["fields"].items()})


def _read(path: Path, key: str) -> tuple[SwimResult, str]:
    """An entry, checked: ValueError naming the defect if it is not a whole entry of ``key``."""
    try:
        with np.load(path, allow_pickle=False) as data:
            contents = {name: np.array(data[name]) for name in data.files}
        manifest, checksum = str(contents.pop("manifest")), str(contents.pop("checksum"))
    except Exception as failure:  # any unreadable file: truncated zip, missing array, object arrays, ...
        raise ValueError(f"unreadable: {type(failure).__name__}") from None
    if checksum != _checksum(manifest, contents):
        raise ValueError("checksum mismatch")
    try:
        header = json.loads(manifest)
        found = (header["format"], header["key"])
    except Exception as failure:  # not JSON, or not a manifest
        raise ValueError(f"no manifest: {type(failure).__name__}") from None
    if found != (SWIM_FORMAT, key):
        raise ValueError(f"format {found[0]} of key {found[1]}, expected format {SWIM_FORMAT} of key {key}")
    try:
        result, worker = _decode(header["result"], contents), str(header["worker"])
    except Exception as failure:  # an unknown type or field, a missing array, a constructor's refusal
        raise ValueError(f"does not rebuild a SwimResult: {type(failure).__name__}: {failure}") from None
    if not isinstance(result, SwimResult):
        raise ValueError(f"holds a {type(result).__name__}, not a SwimResult")
    return result, worker
