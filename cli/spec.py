"""The ``bem swim`` job file: a TOML spec of a swimmer and its fluid (bem/DESIGN.md section 6).

A spec names either a time series of meshes (one period, fixed
connectivity; bem/DESIGN.md section 3) or one of the paper's built-in swimmers
(:data:`validation.paper_swimmers.BUILTINS`), and the fluid.  Keys (units are the
user's; nothing is non-dimensionalised)::

    time_series = "frames/*.vtu"   # file, glob pattern or folder, relative to the spec's folder
    # or
    mesh = "body.stl"              # one mesh: rigid bodies fixed in the body frame (no stroke;
                                   # e.g. sedimentation under gravity)
    # or
    example = "two-spheres"        # a built-in; its shape parameters in [parameters]

    density = 0.05                 # body density rho_p ...
    re_p = 0.01                    # ... or Re_p = rho_p a^2 omega / mu (one of the two)
    viscosity = 1.0                # mu (default 1)
    frequency = 1.0                # radian frequency omega = 2 pi / T ...
    period = 6.283                 # ... or the period T (one of the two)
    samples = 32                   # K time samples per period (default 32, at least 4)
    gravity = [0.0, 0.0, -9.81]    # lab-frame acceleration of gravity (default none)
    fluid_density = 1.0            # rho_f (default 0): the weight is (rho_p - rho_f) V g, the
                                   # buoyancy subtracted; the inertia stays rho_p (Stokes flow)
    # time series only:
    reference_point = [0, 0, 0]    # P, in the meshes' coordinates (default the origin)
    free = ["Uz"]                  # free DOF of P among Ux Uy Uz Ox Oy Oz (default all)
    length = 1.0                   # a in Re_p (default the equal-volume radius)

    [parameters]                   # example only: the paper's names
    beta = 2.0                     # b/a
    eps = 0.1
    amplitude = 1.0                # At = A/a
    theta0 = 45.0                  # degrees
    lambda = 10.0                  # L/a
    gap = 8.14                     # g/a, the scallop's hinge gap (each near tip g a / 2 from P)
    radius = 1.0                   # a
    slip = 0.1                     # squirmer slip amplitude B
    subdivisions = 3               # sphere mesh resolution
    elements_per_arm = 1200        # scallop capsule resolution

A time series needs ``period`` or ``frequency`` and ``density`` or ``re_p``;
a built-in defaults to omega = 1 and its paper's Re_p = 0.01.  ``density`` and
``re_p`` must be positive: every run reports the Stokes limit (Re_p = 0)
and the first-order slope beside the finite-Re_p result.  A ``mesh`` has no
stroke: it takes ``density``, not ``re_p`` (Re_p is built on the stroke's
omega; the period only sets the time sampling), and ``fluid_density``
matters with ``gravity`` only.  Every unknown,
mistyped, missing or conflicting key raises :class:`SpecError` with one line
naming the key and the file.
"""
from __future__ import annotations

import inspect
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from bem.swimmer import DOF_NAMES, RigidPart, Swimmer
from validation.paper_swimmers import BUILTINS, Builtin, element_count

DEFAULT_SAMPLES = 32



@dataclass(frozen=True)
class Parameter:
    """A built-in's shape parameter: its spec / command-line name is the key of :data:`PARAMETERS`.

    keyword : the builder's keyword argument.  option : the command-line option.
    integer : a whole number >= 0.  positive : must be > 0.
    degrees : an angle in degrees in (0, 90) outside, radians in the builder.
    """

    keyword: str
    option: str
    help: str
    integer: bool = False
    positive: bool = False
    degrees: bool = False

    @property
    def domain(self) -> str:
        """The values the parameter may take, in words (for messages)."""
        if self.integer:
            return f"whole numbers >= {1 if self.positive else 0}"
        if self.degrees:
            return "(0, 90) degrees"
        return "(0, inf)" if self.positive else "finite numbers"


PARAMETERS = {
    "beta": Parameter("beta", "--beta", "b/a, radius ratio of the spheres", positive=True),
    "eps": Parameter("eps", "--eps", "eps, the paper's small parameter", positive=True),
    "amplitude": Parameter("amplitude", "--amplitude", "At = A/a, stroke amplitude"),
    "theta0": Parameter("theta0", "--theta0", "mean angle theta0 (degrees)", degrees=True),
    "lambda": Parameter("lam", "--lambda", "L/a, scallop arm length", positive=True),
    "gap": Parameter("gap", "--gap", "g/a, scallop hinge gap: each near arm tip g a / 2 from the hinge "
                     "(default 8.14, fixed whatever theta0)", positive=True),
    "radius": Parameter("radius", "--radius", "a, the length scale", positive=True),
    "slip": Parameter("slip", "--slip", "squirmer slip amplitude B"),
    "subdivisions": Parameter("subdivisions", "--subdivisions", "sphere mesh subdivisions (resolution)",
                              integer=True),
    "elements_per_arm": Parameter("elements_per_arm", "--elements-per-arm", "scallop capsule elements (resolution)",
                                  integer=True, positive=True),
}
"""The one table of the built-ins' shape parameters, by the paper's names."""

_TOP_KEYS = ("time_series", "mesh", "example", "parameters", "density", "re_p", "viscosity", "frequency", "period",
             "samples", "gravity", "fluid_density", "reference_point", "free", "length")
_TIME_SERIES_ONLY = ("reference_point", "free", "length")


NO_STROKE = ("a mesh of rigid bodies has no stroke, so Re_p = rho_p a^2 omega / mu is not defined "
             "(the period only sets the time sampling)")


class SpecError(ValueError):
    """A swim spec (file or command line) that cannot describe a run; the message is one line."""


@dataclass(frozen=True)
class SwimSpec:
    """A swim job: the swimmer's source, its fluid and the time sampling.

    Exactly one of ``time_series``, ``mesh`` and ``example`` is set; at most one of
    ``density`` and ``re_p``; ``frequency`` is the radian frequency omega
    (None: the built-in's default, required for a time series).

    source : where the spec came from (a file path or ``"command line"``), for messages.
    time_series : absolute path, glob pattern or folder of the frames.
    mesh : absolute path of a single mesh of rigid bodies.
    example : name in :data:`validation.paper_swimmers.BUILTINS`; parameters : its shape
        parameters by the paper's names (theta0 in degrees).
    reference_point : (3,) P; free : (6,) bool over ``DOF_NAMES``;
    gravity : (3,) lab frame; fluid_density : rho_f >= 0 (the buoyancy of the weight);
    length : a in Re_p (time series only).
    """

    source: str
    time_series: str | None = None
    mesh: str | None = None
    example: str | None = None
    parameters: dict = field(default_factory=dict)
    density: float | None = None
    re_p: float | None = None
    viscosity: float = 1.0
    frequency: float | None = None
    samples: int = DEFAULT_SAMPLES
    gravity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    fluid_density: float = 0.0
    reference_point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    free: tuple[bool, ...] = (True,) * 6
    length: float | None = None

    @property
    def name(self) -> str:
        if self.example is not None:
            values = example_values(self.example, self.parameters)
            return f"{self.example} ({', '.join(f'{k} = {v:.6g}' for k, v in values.items())})"
        if self.mesh is not None:
            return f"rigid bodies {self.mesh}"
        return f"time series {self.time_series}"


def example_parameters(example: str) -> tuple[str, ...]:
    """Shape parameters (paper's names, :data:`PARAMETERS` keys) the built-in ``example`` takes."""
    taken = inspect.signature(BUILTINS[example]).parameters
    return tuple(name for name, parameter in PARAMETERS.items() if parameter.keyword in taken)


def example_values(example: str, parameters: dict) -> dict:
    """Every shape parameter of the built-in ``example`` by the paper's names (theta0 in degrees):
    ``parameters`` where given, the built-in's defaults elsewhere."""
    return {**_defaults(example), **parameters}


def _defaults(example: str) -> dict:
    """The built-in's default shape parameters by the paper's names (theta0 in degrees)."""
    signature = inspect.signature(BUILTINS[example]).parameters
    values = {name: signature[PARAMETERS[name].keyword].default for name in example_parameters(example)}
    return {name: math.degrees(v) if PARAMETERS[name].degrees else v for name, v in values.items()}


def check_parameter(name: str, value, where: str) -> float | int:
    """One example parameter's value, checked (``where`` names it in the error)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"{where} must be a number, got {value!r}")
    parameter = PARAMETERS[name]
    if parameter.integer:
        if not isinstance(value, int) or value < 0:
            raise SpecError(f"{where} must be a whole number >= 0, got {value!r}")
    elif not math.isfinite(value):
        raise SpecError(f"{where} must be finite, got {value!r}")
    if parameter.positive and not value > 0:
        raise SpecError(f"{where} must be positive, got {value!r}")
    if parameter.degrees and not 0 < value < 90:
        raise SpecError(f"{where} (degrees) must lie in (0, 90), got {value!r}")
    return value


def load_spec(path: str | Path) -> SwimSpec:
    """Read and check the TOML spec at ``path``.

    Raises
    ------
    SpecError
        unreadable file, TOML syntax, unknown / mistyped / missing / conflicting key.
    """
    path = Path(path)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except OSError as error:
        raise SpecError(f"{path}: cannot read the spec: {error.strerror or error}") from None
    except tomllib.TOMLDecodeError as error:
        raise SpecError(f"{path}: not valid TOML: {error}") from None
    except UnicodeDecodeError:
        raise SpecError(f"{path}: not a text file (a spec is TOML, UTF-8 text): give the .toml file") from None
    where = str(path)

    def fail(key: str, message: str) -> SpecError:
        return SpecError(f"{where}: key '{key}': {message}")

    for key in data:
        if key not in _TOP_KEYS:
            raise fail(key, f"unknown key; the keys are {', '.join(_TOP_KEYS)}")

    def number(key: str) -> float | None:
        if key not in data:
            return None
        value = data[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise fail(key, f"must be a finite number, got {value!r}")
        if not value > 0:
            raise fail(key, f"must be positive, got {value!r}")
        return float(value)

    def vector(key: str, default: tuple) -> tuple:
        if key not in data:
            return default
        value = data[key]
        if (not isinstance(value, list) or len(value) != 3
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                       for v in value)):
            raise fail(key, f"must be three finite numbers [x, y, z], got {value!r}")
        return tuple(float(v) for v in value)

    def exclusive(a: str, b: str) -> None:
        if a in data and b in data:
            raise fail(b, f"conflicts with '{a}': give one of the two")

    exclusive("time_series", "example")
    exclusive("time_series", "mesh")
    exclusive("mesh", "example")
    exclusive("density", "re_p")
    exclusive("frequency", "period")
    if "time_series" not in data and "example" not in data and "mesh" not in data:
        raise SpecError(f"{where}: missing required key 'time_series' (frames of one period), 'mesh' "
                        f"or 'example' (one of {', '.join(BUILTINS)})")

    density, re_p = number("density"), number("re_p")
    fluid_density = data.get("fluid_density", 0.0)
    if (isinstance(fluid_density, bool) or not isinstance(fluid_density, (int, float))
            or not (math.isfinite(fluid_density) and fluid_density >= 0)):
        raise fail("fluid_density", f"must be a finite number >= 0, got {fluid_density!r}")
    viscosity = number("viscosity")
    frequency = number("frequency")
    if "period" in data:
        frequency = 2.0 * math.pi / number("period")
    samples = data.get("samples", DEFAULT_SAMPLES)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 4:
        raise fail("samples", f"must be a whole number >= 4, got {samples!r}")
    common = dict(source=where, density=density, re_p=re_p, viscosity=1.0 if viscosity is None else viscosity,
                  frequency=frequency, samples=samples, gravity=vector("gravity", (0.0, 0.0, 0.0)),
                  fluid_density=float(fluid_density))

    if "example" in data:
        example = data["example"]
        if example not in BUILTINS:
            raise fail("example", f"unknown built-in {example!r}; the built-ins are {', '.join(BUILTINS)}")
        for key in _TIME_SERIES_ONLY:
            if key in data:
                raise fail(key, f"applies to time_series specs only (the built-in {example} fixes it)")
        table = data.get("parameters", {})
        if not isinstance(table, dict):
            raise fail("parameters", f"must be a table [parameters], got {table!r}")
        accepted = example_parameters(example)
        parameters = {}
        for key, value in table.items():
            if key not in accepted:
                raise fail(f"parameters.{key}", f"{example} does not take it; it takes {', '.join(accepted)}")
            parameters[key] = check_parameter(key, value, f"{where}: key 'parameters.{key}'")
        return SwimSpec(example=example, parameters=parameters, **common)

    if "parameters" in data:
        raise fail("parameters", "applies to example specs only; a time series has no shape parameters")
    key = "time_series" if "time_series" in data else "mesh"
    series = data[key]
    if not isinstance(series, str) or not series:
        raise fail(key, f"must be a path{', glob pattern or folder' if key == 'time_series' else ''} "
                        f"(a string), got {series!r}")
    if key == "mesh" and re_p is not None:
        raise fail("re_p", f"{NO_STROKE}: give 'density'")
    if key == "mesh" and frequency is None:
        common["frequency"] = frequency = 1.0  # no stroke: the period only sets the sampling
    if frequency is None:
        raise SpecError(f"{where}: missing required key 'period' (or 'frequency', omega = 2 pi / period) "
                        "for a time series")
    if density is None and re_p is None:
        raise SpecError(f"{where}: missing required key 'density' (or 're_p') for a time series")
    free = data.get("free", list(DOF_NAMES))
    if (not isinstance(free, list) or not free or any(name not in DOF_NAMES for name in free)
            or len(set(free)) != len(free)):
        raise fail("free", f"must be a list of distinct names from {' '.join(DOF_NAMES)}, got {free!r}")
    source = {key: str(path.parent / series)}
    return SwimSpec(**source, reference_point=vector("reference_point", (0.0,) * 3),
                    free=tuple(name in free for name in DOF_NAMES), length=number("length"), **common)


def build_swimmer(spec: SwimSpec) -> tuple[Swimmer, Builtin | None]:
    """The swimmer a spec describes, and the built-in (None for a time series).

    For a built-in, ``density`` replaces the density its ``re_p`` gives (the
    built-ins take a = ``radius`` as the length in Re_p); ``gravity`` and
    ``fluid_density`` are set on the swimmer.  A time series is read by :mod:`bem.timeseries`.

    Raises
    ------
    SpecError
        the swimmer cannot be built (with the builder's or reader's reason).
    """
    # the solver's modules load here, not with the command's options (`bem swim --help` stays fast)
    from bem import sampling, timeseries
    from bem.mesh_io import load_surface

    if spec.example is not None:
        kwargs = {PARAMETERS[k].keyword: (math.radians(v) if PARAMETERS[k].degrees else v)
                  for k, v in spec.parameters.items()}
        shape = {k: v for k, v in kwargs.items() if k in ("subdivisions", "elements_per_arm")}
        elements = element_count(spec.example, **shape)
        # before meshing, a huge resolution fails here at once (the samples' memory); the solves' memory is
        # checked once the parts are known, before any solve: the recycled stroke's part by part, dense or
        # hierarchical above the crossover (bem.sampling.sample_period), and a flow's own solve (bem flow)
        sampling.check_memory(elements, spec.samples)
        kwargs["viscosity"] = spec.viscosity
        if spec.frequency is not None:
            kwargs["frequency"] = spec.frequency
        if spec.re_p is not None:
            kwargs["re_p"] = spec.re_p
        try:
            builtin = BUILTINS[spec.example](**kwargs)
        except ValueError as error:
            raise SpecError(f"{spec.source}: {error}") from None
        swimmer = builtin.swimmer
        if spec.density is not None:
            swimmer = replace(swimmer, density=spec.density)
        swimmer = replace(swimmer, gravity=np.array(spec.gravity), fluid_density=spec.fluid_density)
        return swimmer, replace(builtin, swimmer=swimmer)

    if spec.mesh is not None:
        try:
            surface = load_surface(spec.mesh).surface.translated(-np.array(spec.reference_point))
            swimmer = Swimmer((RigidPart(surface),), 2.0 * math.pi / spec.frequency,
                              0.0 if spec.density is None else spec.density, viscosity=spec.viscosity,
                              free=np.array(spec.free), gravity=np.array(spec.gravity), length=spec.length,
                              fluid_density=spec.fluid_density)
        except (ValueError, OSError) as error:
            raise SpecError(f"{spec.source}: mesh {spec.mesh}: {error}") from None
        return swimmer, None
    try:
        frames = timeseries.read_frames(spec.time_series)
        swimmer = timeseries.swimmer_from_frames(
            frames, 2.0 * math.pi / spec.frequency, 0.0 if spec.density is None else spec.density,
            viscosity=spec.viscosity, free=np.array(spec.free), gravity=np.array(spec.gravity),
            length=spec.length, reference_point=spec.reference_point,
            velocities=timeseries.read_velocities(frames))
    except (ValueError, OSError) as error:
        raise SpecError(f"{spec.source}: time_series {spec.time_series}: {error}") from None
    swimmer = replace(swimmer, fluid_density=spec.fluid_density)
    if spec.re_p is not None:
        swimmer = swimmer.with_re_p(spec.re_p)
    return swimmer, None
