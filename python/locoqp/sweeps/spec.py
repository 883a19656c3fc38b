"""The sweep spec (TOML): which scenarios and robots to run, and the parameters to vary.

    [sweep]
    scenario = "stand"              # a scenario preset of task "stand" or "walk", or a list of them
    robot = ["talos", "atlas"]      # built-in robot names or robot TOML files
    duration_s = 3.0                # simulated time of each trial (walks: default the plan plus settling)
    steps = 6                       # walking scenarios on a straight route: footsteps (speed_mps likewise)
    samples = 1                     # random draws per grid point (see below)
    seed = 0                        # seed of the random draws
    simulator = "mujoco"            # or "drake" (the optional drake extra): the simulator of every trial

    [push]                          # one push per trial
    direction_deg = { linspace = [0, 337.5, 16] }   # force direction in W, from +x (forward) towards +y
    impulse_Ns = [20, 40]
    phase = [0, 0.25, 0.5, 0.75]    # walks: gait phase in the stride that starts at liftoff of footstep `step`
    time_s = 1.0                    # or an absolute time (stands: default 1.0 s)

Sections and keys (units in the names) are listed in `SECTIONS`. Every parameter value is one of:

- a scalar: fixed;
- a list, ``{ grid = [...] }``, ``{ linspace = [a, b, n] }`` or ``{ range = [a, b] }`` (integers a..b-1):
  a grid; the trials are the Cartesian product of all grids (and of the robots and scenarios);
- ``{ uniform = [a, b] }``, ``{ randint = [a, b] }`` (a..b-1) or ``{ choice = [...] }``: a seeded random draw,
  ``samples`` draws per grid point. Draw k is the same at every grid point (common random numbers: bins
  differ by the gridded parameters only), generated from ``numpy.random.default_rng([seed, k])``.

Every mistake raises `SweepSpecError` with one line naming the field (``push.impulse_Ns``) and what was
expected.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

try:
    import tomllib
except ImportError:  # Python < 3.11
    import tomli as tomllib

from locoqp.errors import LocoqpInputError
from locoqp.robots.config import RobotConfigError, parse_config
from locoqp.robots.robot import builtin_robots
from locoqp.scenarios import SCENARIOS
from locoqp.simulation.factory import SIMULATORS, drake_available

MUJOCO_ONLY_SECTIONS = ("friction", "model_error")  # they change the compiled MuJoCo model


class SweepSpecError(LocoqpInputError):
    """A sweep spec that cannot be run: the message names the field and what was expected."""


@dataclass(frozen=True)
class Key:
    """One spec key: its kind ("float", "int", "str"), the closed range [lo, hi] (hi_open: [lo, hi)), a note."""

    kind: str
    lo: float | None = None
    hi: float | None = None
    note: str = ""
    hi_open: bool = False
    choices: tuple = ()


# Parameter sections: every key may be swept. Ranges are what the plant and scenarios can represent.
SECTIONS: dict[str, dict[str, Key]] = {
    "push": {
        "direction_deg": Key("float", -360.0, 360.0, "force direction in W, degrees from +x towards +y"),
        "impulse_Ns": Key("float", 0.0, 500.0, "N s"),
        "duration_s": Key("float", 0.005, 2.0, "s"),
        "time_s": Key("float", 0.0, 600.0, "s after the start"),
        "phase": Key("float", 0.0, 1.0, "fraction of the stride", hi_open=True),
        "step": Key("int", 0, 1000, "footstep whose liftoff starts the stride"),
        "body": Key("str", note="a robot link (or its config's [links] alias: torso, left_hand...)"),
        "stepping": Key("int", 0, 1, "1: the controller recovers by stepping (C++ re-plan on the tick), 0: not"),
    },
    "terrain": {
        "kind": Key("str", choices=("flat", "rough")),
        "seed": Key("int", 0, 2**31 - 1),
        "amplitude_m": Key("float", 0.0, 0.2, "m, peak height of the rough ground"),
    },
    "friction": {
        "coefficient": Key("float", 0.01, 5.0, "Coulomb friction of the feet on the ground (plant only)"),
    },
    "payload": {
        "mass_kg": Key("float", 0.0, 200.0, "kg"),
        "link": Key("str", note="a robot link or [links] alias (default left_hand)"),
    },
    "model_error": {
        "link_mass_scale": Key("float", 0.1, 5.0, "x every link mass (plant only)"),
        "com_scale": Key("float", 0.0, 5.0, "x every link COM offset in its body frame (plant only)"),
        "inertia_scale": Key("float", 0.1, 5.0, "x every link rotational inertia (plant only)"),
        "motor_torque_scale": Key("float", 0.1, 5.0, "x applied / commanded torque"),
        "joint_friction_Nm": Key("float", 0.0, 100.0, "N m, dry friction of every actuated joint"),
        "joint_damping_Nms_per_rad": Key("float", 0.0, 100.0, "N m s/rad, viscous damping of every actuated joint"),
    },
    "estimation": {
        "noise_scale": Key("float", 0.0, 100.0, "x the plausible estimator's noise std (noisy preset)"),
        "bias_scale": Key("float", 0.0, 100.0, "x its constant biases"),
        "latency_s": Key("float", 0.0, 0.5, "s, age of the state the controller sees"),
        "dropout": Key("float", 0.0, 1.0, "probability that a tick gets no new estimate", hi_open=True),
        "seed": Key("int", 0, 2**31 - 1),
    },
}

SWEEP_KEYS = {
    "scenario": Key("str"), "robot": Key("str"),
    "duration_s": Key("float", 0.01, 3600.0, "s"),
    "steps": Key("int", 1, 200), "speed_mps": Key("float", 0.01, 2.0, "m/s"),
    "samples": Key("int", 1, 10**7), "seed": Key("int", 0, 2**31 - 1),
    "simulator": Key("str", choices=SIMULATORS, note="the simulator of every trial"),
    "name": Key("str"), "description": Key("str"),
}

GRID_FORMS = ("grid", "linspace", "range")
RANDOM_FORMS = ("uniform", "randint", "choice")


@dataclass(frozen=True)
class Trial:
    """One run: a robot, a scenario and its parameters {section: {key: value}}. ``id`` is stable: a hash of
    the three (so a resumed sweep recognises what it has done)."""

    id: str
    robot: str
    scenario: str
    params: dict

    def to_dict(self) -> dict:
        return {"id": self.id, "robot": self.robot, "scenario": self.scenario, "params": self.params}


@dataclass
class SweepSpec:
    raw: dict  # the TOML as parsed (written to the manifest)
    scenarios: list
    robots: list
    duration_s: float | None
    steps: int | None
    speed_mps: float | None
    samples: int
    seed: int
    simulator: str = "mujoco"
    fixed: dict = field(default_factory=dict)  # (section, key) -> value
    grids: dict = field(default_factory=dict)  # (section, key) -> list of values
    draws: dict = field(default_factory=dict)  # (section, key) -> (form, args)

    @property
    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.raw, sort_keys=True, default=str).encode()).hexdigest()[:16]

    def run_options(self) -> dict:
        """The per-trial options that are not parameters (the same for every trial)."""
        return {"duration_s": self.duration_s, "steps": self.steps, "speed_mps": self.speed_mps,
                "simulator": self.simulator}

    def trials(self) -> list:
        """All trials, in a stable order: the grid points (sections and keys in spec order, the first key
        outermost), the random samples, then the robots and scenarios innermost (so that a sweep cut short
        covers every robot and scenario alike)."""
        grid_keys = list(self.grids)
        grid_points = list(itertools.product(*(self.grids[k] for k in grid_keys)))
        samples = [self._draw(k) for k in range(self.samples)] if self.draws else [{}]
        out, seen = [], {}
        for point, drawn, robot, scenario in itertools.product(grid_points, samples, self.robots, self.scenarios):
            flat = dict(self.fixed)
            flat.update(zip(grid_keys, point))
            flat.update(drawn)
            params: dict = {}
            for (section, key), value in flat.items():
                params.setdefault(section, {})[key] = value
            tid = trial_id(robot, scenario, params)
            if tid in seen:
                raise SweepSpecError(f"the spec gives the same trial twice ({robot}, {scenario}, {params}): "
                                     f"a repeated grid value or too few distinct random values")
            seen[tid] = True
            out.append(Trial(tid, robot, scenario, params))
        return out

    def _draw(self, k: int) -> dict:
        rng = np.random.default_rng([self.seed, k])
        out = {}
        for (section, key), (form, args) in self.draws.items():
            kind = SECTIONS[section][key].kind
            if form == "uniform":
                out[(section, key)] = float(rng.uniform(args[0], args[1]))
            elif form == "randint":
                out[(section, key)] = int(rng.integers(args[0], args[1]))
            else:
                v = args[int(rng.integers(len(args)))]
                out[(section, key)] = float(v) if kind == "float" else v
        return out


def trial_id(robot: str, scenario: str, params: dict) -> str:
    text = json.dumps({"robot": robot, "scenario": scenario, "params": params}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# ------------------------------------------------------------------------------------------ parsing
def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a sweep spec file (see the module docstring)."""
    try:
        with Path(path).open("rb") as f:
            return parse_spec(tomllib.load(f))
    except FileNotFoundError:
        raise SweepSpecError(f"sweep spec: no such file {str(path)!r}") from None
    except OSError as exc:
        raise SweepSpecError(f"sweep spec {str(path)!r}: cannot read it ({exc.strerror})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:  # TOML is UTF-8 text
        raise SweepSpecError(f"sweep spec {str(path)!r}: not valid TOML: {exc}") from None


def _check_robot(name: str) -> None:
    """A built-in robot name or a robot TOML file that parses (checked before any worker starts, as `Robot.load`
    would in every trial)."""
    if "/" not in name and "\\" not in name and not name.endswith(".toml"):
        if name not in builtin_robots():
            raise SweepSpecError(f"sweep.robot: unknown robot {name!r}; expected one of {builtin_robots()} "
                                 "or a robot TOML file")
        return
    try:
        parse_config(name)
    except RobotConfigError as exc:
        raise SweepSpecError(f"sweep.robot: {exc}") from None


def parse_spec(raw: dict) -> SweepSpec:
    """Check a parsed spec and build the `SweepSpec` (raises `SweepSpecError` naming the field)."""
    for section in raw:
        if section != "sweep" and section not in SECTIONS:
            raise SweepSpecError(f"[{section}]: unknown section; expected one of: sweep, {', '.join(SECTIONS)}")
    head = raw.get("sweep")
    if not isinstance(head, dict):
        raise SweepSpecError("[sweep]: missing section (it names the scenario and the robot)")
    for key in head:
        if key not in SWEEP_KEYS:
            raise SweepSpecError(f"sweep.{key}: unknown key; expected one of: {', '.join(SWEEP_KEYS)}")
    runnable = [n for n, s in SCENARIOS.items() if s.task in ("stand", "walk")]
    if "scenario" not in head:
        raise SweepSpecError(f"sweep.scenario: missing; expected a scenario name or a list of them ({', '.join(runnable)})")
    scenarios = _name_list(head["scenario"], "sweep.scenario")
    for s in scenarios:
        if s not in runnable:
            raise SweepSpecError(f"sweep.scenario: unknown scenario {s!r}; expected one of: {', '.join(runnable)} "
                                 f"(the push scenario's bisection is a sweep of its own: use [push])")
    robots = _name_list(head.get("robot", "talos"), "sweep.robot")
    for r in robots:
        _check_robot(r)
    for key in ("duration_s", "steps", "speed_mps", "samples", "seed", "simulator", "name", "description"):
        if key in head:
            _check_value(head[key], f"sweep.{key}", SWEEP_KEYS[key])
    specs = [SCENARIOS[s] for s in scenarios]
    for key in ("steps", "speed_mps"):
        if key in head:
            bad = [s.name for s in specs if s.task != "walk" or s.route != "straight"]
            if bad:
                raise SweepSpecError(f"sweep.{key}: applies to straight walks only, not to {', '.join(bad)}")
    spec = SweepSpec(raw=raw, scenarios=scenarios, robots=robots, duration_s=head.get("duration_s"),
                     steps=head.get("steps"), speed_mps=head.get("speed_mps"), samples=head.get("samples", 1),
                     seed=head.get("seed", 0), simulator=head.get("simulator", "mujoco"))
    for section, keys in SECTIONS.items():
        table = raw.get(section)
        if table is None:
            continue
        if not isinstance(table, dict):
            raise SweepSpecError(f"[{section}]: expected a table of keys ({', '.join(keys)})")
        for key, value in table.items():
            if key not in keys:
                raise SweepSpecError(f"{section}.{key}: unknown key; expected one of: {', '.join(keys)}")
            _parse_param(spec, section, key, value, keys[key])
    _check_combinations(spec, specs)
    _check_simulator(spec)
    return spec


def _name_list(value, where: str) -> list:
    names = value if isinstance(value, list) else [value]
    if not names or not all(isinstance(n, str) and n for n in names):
        raise SweepSpecError(f"{where}: expected a name or a non-empty list of names, got {value!r}")
    if len(set(names)) != len(names):
        raise SweepSpecError(f"{where}: a name is listed twice in {value!r}")
    return names


def _check_value(v, where: str, key: Key):
    """Check one value against its key; returns it (ints stay ints, floats become floats)."""
    if key.kind == "str":
        if not isinstance(v, str) or not v:
            raise SweepSpecError(f"{where}: expected a name (string), got {v!r}")
        if key.choices and v not in key.choices:
            note = f" ({key.note})" if key.note else ""
            raise SweepSpecError(f"{where}: expected one of {', '.join(map(repr, key.choices))}, got {v!r}{note}")
        return v
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (key.kind == "int" and not isinstance(v, int)):
        raise SweepSpecError(f"{where}: expected {'an integer' if key.kind == 'int' else 'a number'}, got {v!r}")
    if not math.isfinite(v):
        raise SweepSpecError(f"{where}: expected a finite number, got {v!r}")
    above = v >= key.hi if key.hi_open else v > key.hi
    if (key.lo is not None and v < key.lo) or (key.hi is not None and above):
        bracket = ")" if key.hi_open else "]"
        unit = f" ({key.note})" if key.note else ""
        raise SweepSpecError(f"{where}: expected a value in [{key.lo:g}, {key.hi:g}{bracket}{unit}, got {v!r}")
    return float(v) if key.kind == "float" else v


def _parse_param(spec: SweepSpec, section: str, key: str, value, k: Key) -> None:
    where = f"{section}.{key}"
    if isinstance(value, list):
        value = {"grid": value}
    if not isinstance(value, dict):
        spec.fixed[(section, key)] = _check_value(value, where, k)
        return
    if len(value) != 1 or next(iter(value)) not in GRID_FORMS + RANDOM_FORMS:
        raise SweepSpecError(f"{where}: expected a value, a list, or a table with one of "
                             f"{', '.join(GRID_FORMS + RANDOM_FORMS)}; got keys {sorted(value)}")
    form, args = next(iter(value.items()))
    if not isinstance(args, list):
        raise SweepSpecError(f"{where}.{form}: expected a list, got {args!r}")
    if form in ("grid", "choice"):
        if not args:
            raise SweepSpecError(f"{where}.{form}: expected a non-empty list")
        vals = [_check_value(a, f"{where}.{form}[{i}]", k) for i, a in enumerate(args)]
        if len(set(vals)) != len(vals):
            raise SweepSpecError(f"{where}.{form}: a value is listed twice in {args!r}")
        if form == "grid":
            spec.grids[(section, key)] = vals
        else:
            spec.draws[(section, key)] = (form, vals)
        return
    if k.kind == "str":
        raise SweepSpecError(f"{where}: {form} needs numbers; use grid or choice for names")
    if form == "linspace":
        if len(args) != 3 or isinstance(args[2], bool) or not isinstance(args[2], int) or args[2] < 1:
            raise SweepSpecError(f"{where}.linspace: expected [first, last, count >= 1], got {args!r}")
        a, b = (_check_value(x, f"{where}.linspace", k) for x in args[:2])
        vals = [float(x) for x in np.linspace(a, b, args[2])]
        if k.kind == "int":
            vals = [int(round(x)) for x in vals]
        for v in vals:
            _check_value(v, f"{where}.linspace", k)
        spec.grids[(section, key)] = vals
        return
    ints = form in ("range", "randint")
    if len(args) != 2 or (ints and not all(isinstance(x, int) and not isinstance(x, bool) for x in args)):
        what = "[first, end) integers" if ints else "[low, high]"
        raise SweepSpecError(f"{where}.{form}: expected {what}, got {args!r}")
    if ints and k.kind != "int":
        raise SweepSpecError(f"{where}.{form}: integer ranges apply to integer keys; use linspace or uniform")
    if not args[0] < args[1]:
        raise SweepSpecError(f"{where}.{form}: expected low < high, got {args!r}")
    last = args[1] - 1 if ints else args[1]
    _check_value(args[0], f"{where}.{form}", k)
    _check_value(last, f"{where}.{form}", k)
    if form == "range":
        spec.grids[(section, key)] = list(range(args[0], args[1]))
    else:
        spec.draws[(section, key)] = (form, [float(x) for x in args] if form == "uniform" else list(args))


def _keys(spec: SweepSpec, section: str) -> set:
    return {k for (s, k) in itertools.chain(spec.fixed, spec.grids, spec.draws) if s == section}


def _check_combinations(spec: SweepSpec, scenario_specs) -> None:
    push = _keys(spec, "push")
    if push and "impulse_Ns" not in push:
        raise SweepSpecError("push.impulse_Ns: missing (a [push] section needs the impulse)")
    if "time_s" in push and ({"phase", "step"} & push):
        raise SweepSpecError("push.phase: give either push.time_s or push.phase (and push.step), not both")
    if {"phase", "step"} & push:
        standing = [s.name for s in scenario_specs if s.task != "walk"]
        if standing:
            raise SweepSpecError(f"push.phase: a gait phase applies to walking scenarios only, not to {', '.join(standing)}")
    terrain = _keys(spec, "terrain")
    if terrain and "kind" not in terrain:
        raise SweepSpecError("terrain.kind: missing (flat or rough)")
    if terrain - {"kind"} and spec.fixed.get(("terrain", "kind")) == "flat":
        raise SweepSpecError(f"terrain.{sorted(terrain - {'kind'})[0]}: applies to terrain.kind = 'rough' only")
    if _keys(spec, "payload") and "mass_kg" not in _keys(spec, "payload"):
        raise SweepSpecError("payload.mass_kg: missing (a [payload] section needs the mass)")
    if _keys(spec, "payload") and _keys(spec, "model_error"):
        raise SweepSpecError("[model_error]: cannot be combined with [payload] (MuJoCo fuses the payload into its "
                             "link, which the link scaling would scale too)")


def _check_simulator(spec: SweepSpec) -> None:
    if spec.simulator != "drake":
        return
    for section in MUJOCO_ONLY_SECTIONS:
        if _keys(spec, section):
            raise SweepSpecError(f"[{section}]: applies to sweep.simulator = 'mujoco' only (it changes the compiled "
                                 f"MuJoCo model), not to 'drake'")
    if not drake_available():
        raise SweepSpecError("sweep.simulator: 'drake' needs Drake, which is not installed: pip install \".[drake]\" "
                             "(the drake wheel, >= 1.51)")
