"""A sweep specification (TOML) and its expansion into validated cases.

File format (docs/SWEEPS.md)::

    [sweep]
    vehicles = ["hmmwv-isa"]        # packaged names or paths (relative to the spec file)
    cycles = ["paper-combined"]     # packaged names or CSV paths
    strategy = "paper"              # or { name = "paper", shutoff = false }
    charge_balance = true           # true / "j1711": two-run J1711 fit; "search"; false
    model = "forward"               # or "quasi-static"
    baseline = "hmmwv"              # optional: the fuel saving is against this vehicle
    [grid]                          # full factorial
    "isa.power_max_kW" = [5, 10, 20]
    [sample]                        # space filling (scipy.stats.qmc), crossed with the grid
    method = "sobol"                # or "lhs"
    n = 64
    "body.test_mass_kg" = [3500, 4700]

A parameter is a vehicle key path ``section.key`` (``key`` alone for a top-level key) or
``strategy.OPTION`` (an option of the strategy object; its values, and the [sweep] strategy's
options, are checked against the type of the strategy class's field when the spec is read).  Every variant is built with
:meth:`Vehicle.modified <isasim.Vehicle.modified>` (the vehicle file's own validation)
and its strategy is checked against it before any run: an error names the spec file,
the variant and its parameters, and the key.
"""
from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cycles import load_cycle
from ..errors import InputError, InputWarning, warn_user
from ..schema import _show, load_toml, whole_number
from ..simulation.quasi_static import DT_MAX_S as QS_DT_MAX_S, DT_MIN_S as QS_DT_MIN_S
from ..simulation.simulate import (DEFAULT_DT_S, DT_MAX_S, DT_MIN_S, MODELS, STRATEGY_NAMES, default_strategy,
                                   step_counts)
from ..strategies.base import option_kinds, option_problem
from ..vehicle import HYBRID_SCHEMA, SCHEMA, conventional_counterpart, load_vehicle, source_files

SWEEP_KEYS = ("vehicles", "cycles", "strategy", "charge_balance", "model", "baseline", "baseline_parameters",
              "batch_size", "dt_s")
SAMPLE_METHODS = ("sobol", "lhs")
CHARGE_BALANCE = {True: "j1711", False: "none", "j1711": "j1711", "search": "search", "rate": "rate", "none": "none"}
#: A baseline gets no parameter of the hardware a hybrid adds (by definition of the key).
NOT_ON_BASELINE = ("body.added_mass_kg",)
MAX_CASES = 1_000_000
AUTO_BATCHES = 32            # automatic batch size: about this many batches, 1 to MAX_AUTO_BATCH cases each
MAX_AUTO_BATCH = 100


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, checked sweep specification (not yet expanded)."""

    source: str
    base_dir: Path
    vehicles: tuple
    cycles: tuple
    strategy: str
    strategy_options: dict
    charge_balance: str
    model: str
    baseline: str | None
    baseline_parameters: tuple | None
    batch_size: int | None
    dt_s: float | None
    grid: dict
    sample: dict | None
    document: dict = field(repr=False)

    @property
    def parameters(self) -> list[str]:
        """Parameter key paths: the grid's, then the sample's, in the file's order."""
        return list(self.grid) + list(self.sample["ranges"] if self.sample else ())


@dataclass(frozen=True)
class Case:
    """One run of the sweep (a variant on a schedule), everything a worker needs to do it."""

    case_id: str
    role: str                 # "design" or "baseline"
    variant: int
    vehicle_entry: str
    cycle_entry: str
    params: dict
    vehicle: object = field(repr=False)
    strategy: object = field(repr=False)
    model: str = "forward"
    charge_balance: str = "none"
    dt_s: float | None = None
    baseline_case: str = ""
    rate_vehicle: object = field(default=None, repr=False)   # charge_balance "rate": whose rate
    rate_key: str = ""                                         # digest of that vehicle and the schedule


def _bad(source, where, msg):
    return InputError(f"{source}: {where}: {msg}")


def _suggest(name, known):
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _strings(source, key, value):
    if isinstance(value, str):
        value = [value]
    if not (isinstance(value, list) and value and all(isinstance(v, str) and v.strip() for v in value)):
        raise _bad(source, f"[sweep] {key}", f"expected a name or path, or a non-empty list of them, got {value!r}")
    return tuple(value)


def _typed(value, kind):
    """``value`` of a parameter of ``kind`` (:func:`_field_kind`): a whole number given as a float
    (``20.0``) as the int (:func:`isasim.schema.whole_number`, the vehicle files' rule), so that its
    column holds ints; any other value as given (checked as the key's or the option's)."""
    n = whole_number(value) if kind == "int" else None
    return value if n is None else n


def _count(source, where, value, lo, hi, what):
    """A whole number of the spec (``batch_size``, ``n``, ``seed``; ``20.0`` is 20) from ``lo`` to ``hi``."""
    n = whole_number(value)
    if n is None or not lo <= n <= hi:
        raise _bad(source, where, f"{value!r}: expected {what}")
    return n


def _flatten(table: dict, prefix="") -> dict:
    """``{"isa": {"power_max_kW": [...]}}`` (an unquoted dotted TOML key) as ``{"isa.power_max_kW": [...]}``."""
    out = {}
    for key, value in table.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, path + "."))
        else:
            out[path] = value
    return out


def _check_path(source, where, path):
    parts = path.split(".")
    if len(parts) > 2 or not all(p.strip() for p in parts):
        raise _bad(source, f"{where} \"{path}\"", "expected a key path 'section.key' (or a top-level 'key', or "
                                                   "'strategy.OPTION')")
    if parts[0] == "extends":
        raise _bad(source, f"{where} \"{path}\"", "'extends' cannot be a parameter: list the vehicles instead")
    known = [f"{s}.{k}" if s else k for sch in (SCHEMA, HYBRID_SCHEMA) for s in sch for k in sch[s]]
    if len(parts) == 2 and parts[0] == "strategy":
        return
    if path not in known:
        raise _bad(source, f"{where} \"{path}\"", "not a vehicle key" + _suggest(path, known))


def _field_kind(path, strategy) -> str | None:
    """The kind of a parameter: its vehicle field's, or its option's of strategy ``strategy``."""
    section, _, key = path.rpartition(".")
    if section == "strategy":
        return option_kinds(STRATEGY_NAMES[strategy]).get(key)
    for sch in (SCHEMA, HYBRID_SCHEMA):
        if section in sch and key in sch[section]:
            return sch[section][key].kind
    return None


def _whole_steps(path, strategy) -> tuple[int, int]:
    """``(offset, step)``: the whole numbers a parameter of kind "int" takes are ``offset + step k``;
    a strategy option's from its class's ``option_steps`` (ECMS's ``n_levels``: odd, ``(1, 2)``),
    ``(0, 1)`` otherwise."""
    section, _, key = path.rpartition(".")
    if section == "strategy":
        return getattr(STRATEGY_NAMES[strategy], "option_steps", {}).get(key, (0, 1))
    return 0, 1


def _nearest_whole(value, lo, hi, offset, step) -> int | None:
    """The whole number ``offset + step k`` in ``[lo, hi]`` nearest ``value`` (None if there is none)."""
    k_lo, k_hi = math.ceil((lo - offset) / step), math.floor((hi - offset) / step)
    if k_lo > k_hi:
        return None
    return offset + step * min(max(round((value - offset) / step), k_lo), k_hi)


def _whole_numbers(offset, step) -> str:
    return {(0, 1): "whole numbers", (1, 2): "odd whole numbers"}.get((offset, step),
                                                                   f"whole numbers {offset} + {step} k")


def _check_sampled_whole_numbers(source, strategy, sample):
    """A sampled parameter of kind "int" has a value it takes inside its range (``[10.2, 10.8]`` has no
    whole number, ``strategy.n_levels = [20, 20.5]`` no odd one)."""
    for path, (lo, hi) in (sample["ranges"].items() if sample else ()):
        if _field_kind(path, strategy) == "int":
            offset, step = _whole_steps(path, strategy)
            if _nearest_whole(lo, lo, hi, offset, step) is None:
                raise _bad(source, f"[sample] \"{path}\"", f"[{_show(lo)}, {_show(hi)}]: the range holds none of the "
                           f"values it takes ({_whole_numbers(offset, step)})")


def load_spec(spec) -> SweepSpec:
    """Parse and check a sweep spec: a TOML path, a parsed dict, or a :class:`SweepSpec` (returned as is)."""
    if isinstance(spec, SweepSpec):
        return spec
    if isinstance(spec, dict):
        doc, source, base_dir = spec, "sweep spec", Path.cwd()
    else:
        path = Path(spec)
        doc, source, base_dir = load_toml(path), str(path), path.parent
    if not isinstance(doc, dict):
        raise InputError(f"{source}: expected a table with [sweep], [grid] and/or [sample]")
    unknown = [k for k in doc if k not in ("sweep", "grid", "sample")]
    if unknown:
        raise _bad(source, f"[{unknown[0]}]", "unknown section (expected [sweep], [grid], [sample])"
                   + _suggest(unknown[0], ("sweep", "grid", "sample")))
    sw = doc.get("sweep")
    if not isinstance(sw, dict):
        raise InputError(f"{source}: missing section [sweep] (vehicles = [...], cycles = [...])")
    for key in sw:
        if key not in SWEEP_KEYS:
            raise _bad(source, f"[sweep] {key}", "unknown key" + _suggest(key, SWEEP_KEYS))
    for key in ("vehicles", "cycles"):
        if key not in sw:
            raise _bad(source, "[sweep]", f"missing key '{key}'")
    model = sw.get("model", "forward")
    if model not in MODELS:
        raise _bad(source, "[sweep] model", f"{model!r}: expected one of {', '.join(MODELS)}")
    strategy, options = _strategy_entry(source, sw.get("strategy", "none" if model != "forward" else "paper"))
    if model != "forward" and strategy != "none":
        raise _bad(source, "[sweep] strategy", f"model {model!r} takes no strategy (its hybrid runs the ISA idle)")
    cb = sw.get("charge_balance", False)
    if not isinstance(cb, (bool, str)) or cb not in CHARGE_BALANCE:
        raise _bad(source, "[sweep] charge_balance", f"{cb!r}: expected true (\"j1711\"), false, \"search\" or \"rate\"")
    if CHARGE_BALANCE[cb] == "rate" and model != "forward":
        raise _bad(source, "[sweep] charge_balance", "\"rate\" is fitted to forward runs of the paper's base hybrid: "
                   "model = \"forward\" only")
    batch = sw.get("batch_size")
    if batch is not None:
        batch = _count(source, "[sweep] batch_size", batch, 1, 10_000, "a whole number of runs from 1 to 10000")
    dt = sw.get("dt_s")
    lo, hi = (QS_DT_MIN_S, QS_DT_MAX_S) if model == "quasi-static" else (DT_MIN_S, DT_MAX_S)
    if dt is not None and (isinstance(dt, bool) or not isinstance(dt, (int, float)) or not lo <= dt <= hi):
        raise _bad(source, "[sweep] dt_s", f"{dt!r}: expected a time step from {lo:g} to {hi:g} s (model {model})")
    if CHARGE_BALANCE[cb] == "rate" and dt is not None:
        raise _bad(source, "[sweep] dt_s", "the rate of charge_balance = \"rate\" is fitted at the default step: "
                   "leave dt_s out")
    baseline = sw.get("baseline")
    if baseline is not None and not (isinstance(baseline, str) and baseline.strip()):
        raise _bad(source, "[sweep] baseline", f"{baseline!r}: expected a vehicle name or path")
    bp = sw.get("baseline_parameters")
    if bp is not None and not (isinstance(bp, list) and all(isinstance(p, str) for p in bp)):
        raise _bad(source, "[sweep] baseline_parameters", f"{bp!r}: expected a list of key paths")

    grid = {path: [_typed(v, _field_kind(path, strategy)) for v in values]
            for path, values in _grid(source, doc.get("grid", {})).items()}
    sample = _sample(source, doc.get("sample"))
    _check_strategy_parameters(source, strategy, grid, sample)
    _check_sampled_whole_numbers(source, strategy, sample)
    names = list(grid) + list(sample["ranges"] if sample else ())
    dup = [p for p in names if names.count(p) > 1]
    if dup:
        raise _bad(source, f"\"{dup[0]}\"", "given in both [grid] and [sample]")
    if bp is not None:
        for p in bp:
            if p not in names:
                raise _bad(source, f"[sweep] baseline_parameters \"{p}\"", "not a parameter of [grid] or [sample]")
    return SweepSpec(source=source, base_dir=base_dir, vehicles=_strings(source, "vehicles", sw["vehicles"]),
                     cycles=_strings(source, "cycles", sw["cycles"]), strategy=strategy, strategy_options=options,
                     charge_balance=CHARGE_BALANCE[cb], model=model, baseline=baseline,
                     baseline_parameters=None if bp is None else tuple(bp), batch_size=batch,
                     dt_s=None if dt is None else float(dt), grid=grid, sample=sample, document=doc)


def _strategy_entry(source, value):
    if isinstance(value, str):
        name, options = value, {}
    elif isinstance(value, dict) and isinstance(value.get("name"), str):
        options = {k: v for k, v in value.items() if k != "name"}
        name = value["name"]
    else:
        raise _bad(source, "[sweep] strategy", f"{value!r}: expected a name or {{ name = \"paper\", OPTION = ... }}")
    key = name.strip().lower()
    if key not in STRATEGY_NAMES:
        raise _bad(source, "[sweep] strategy", f"{name!r}: expected one of {', '.join(STRATEGY_NAMES)}")
    for option, v in options.items():
        _check_option(source, "[sweep]", key, option, v)
    options = {option: _typed(v, _field_kind(f"strategy.{option}", key)) for option, v in options.items()}
    try:
        STRATEGY_NAMES[key](**options)           # the class's own range checks (the vehicle's window: per variant)
    except InputError as exc:
        raise _bad(source, "[sweep] strategy", str(exc)) from None
    return key, options


def _option_kind(source, where, strategy, option):
    """The kind of option ``option`` of strategy ``strategy`` (:func:`option_kinds`, read from the strategy
    class's fields); InputError naming ``where`` if it has no such option."""
    kinds = option_kinds(STRATEGY_NAMES[strategy])
    if option not in kinds:
        raise _bad(source, f"{where} strategy.{option}", f"not an option of strategy '{strategy}' "
                   f"(options: {', '.join(kinds) or 'none'})" + _suggest(option, kinds))
    return kinds[option]


def _check_option(source, where, strategy, option, value):
    """InputError (``SPEC: [grid] strategy.shutoff = "no": expected true or false``) unless ``value`` is of
    the option's type.  Its range is the class's own check: of the [sweep] options when the spec is
    read, of each variant's options (with the grid's and the sample's) when it is built."""
    problem = option_problem(_option_kind(source, where, strategy, option), value)
    if problem:
        raise _bad(source, f"{where} strategy.{option} = {_show(value)}", problem)


def _check_strategy_parameters(source, strategy, grid, sample):
    """Every value of a ``strategy.OPTION`` parameter of the grid is of the option's type, so that a
    column of the table holds one type (a bool column and a float one, from two batches, cannot be
    read as one table); a sampled option takes numbers."""
    for path, values in grid.items():
        section, _, option = path.partition(".")
        if section == "strategy":
            for value in values:
                _check_option(source, "[grid]", strategy, option, value)
    for path in sample["ranges"] if sample else ():
        section, _, option = path.partition(".")
        if section == "strategy":
            kind = _option_kind(source, "[sample]", strategy, option)
            if kind not in ("float", "int"):
                raise _bad(source, f"[sample] \"{path}\"", f"a sampled parameter takes numbers; {path} is "
                           f"{'true or false' if kind == 'bool' else 'not a number'}: give its values in [grid]")


def _grid(source, table):
    if not isinstance(table, dict):
        raise _bad(source, "[grid]", "expected a section of key path = [values]")
    grid = {}
    for path, values in _flatten(table).items():
        _check_path(source, "[grid]", path)
        if not isinstance(values, list) or not values:
            raise _bad(source, f"[grid] \"{path}\"", f"expected a non-empty list of values, got {values!r}")
        grid[path] = list(values)
    return grid


def _sample(source, table):
    if table is None:
        return None
    if not isinstance(table, dict):
        raise _bad(source, "[sample]", "expected a section: method, n, seed and key path = [low, high]")
    table = dict(table)
    method, n, seed = table.pop("method", "sobol"), table.pop("n", None), table.pop("seed", 0)
    if method not in SAMPLE_METHODS:
        raise _bad(source, "[sample] method", f"{method!r}: expected one of {', '.join(SAMPLE_METHODS)}")
    n = _count(source, "[sample] n", n, 1, MAX_CASES, "the number of design points, a whole number from 1")
    seed = _count(source, "[sample] seed", seed, 0, math.inf, "a whole number of at least 0")
    ranges = {}
    for path, rng in _flatten(table).items():
        _check_path(source, "[sample]", path)
        ok = (isinstance(rng, list) and len(rng) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                             and math.isfinite(x) for x in rng) and rng[0] < rng[1])
        if not ok:
            raise _bad(source, f"[sample] \"{path}\"", f"{rng!r}: expected a range [low, high] with low < high")
        ranges[path] = (rng[0], rng[1])
    if not ranges:
        raise _bad(source, "[sample]", "no parameter ranges (key path = [low, high])")
    return {"method": method, "n": n, "seed": seed, "ranges": ranges}


def _unit_points(method, d, n, seed) -> np.ndarray:
    """``n`` points in the unit cube [0, 1)^d (scipy.stats.qmc; scrambled Sobol' or Latin hypercube)."""
    from scipy.stats import qmc
    cls = qmc.Sobol if method == "sobol" else qmc.LatinHypercube
    try:
        engine = cls(d, scramble=True, rng=seed)
    except TypeError:                        # scipy < 1.15 calls it seed
        engine = cls(d, scramble=True, seed=seed)
    with warnings.catch_warnings():          # Sobol' warns when n is not a power of 2 (balance only)
        warnings.simplefilter("ignore", UserWarning)
        return engine.random(n)


def design_points(spec: SweepSpec) -> list[dict]:
    """Every design point (parameter path -> value): the grid's full factorial crossed with the sample."""
    grid = [dict(zip(spec.grid, combo)) for combo in itertools.product(*spec.grid.values())] or [{}]
    if spec.sample is None:
        return grid
    paths = list(spec.sample["ranges"])
    unit = _unit_points(spec.sample["method"], len(paths), spec.sample["n"], spec.sample["seed"])
    # a whole-number parameter's (offset, step), once: its values are the nearest it takes, in the range
    steps = {path: _whole_steps(path, spec.strategy) for path in paths if _field_kind(path, spec.strategy) == "int"}
    samples = []
    for row in unit:
        point = {}
        for path, u in zip(paths, row):
            lo, hi = spec.sample["ranges"][path]
            value = lo + float(u) * (hi - lo)
            point[path] = _nearest_whole(value, lo, hi, *steps[path]) if path in steps else value
        samples.append(point)
    return [{**g, **s} for g in grid for s in samples]


def _changes(params: dict) -> tuple[dict, dict]:
    """``(vehicle changes section -> key -> value, strategy options)`` of a design point."""
    changes, options = {}, {}
    for path, value in params.items():
        section, _, key = path.rpartition(".")
        if section == "strategy":
            options[key] = value
        elif section:
            changes.setdefault(section, {})[key] = value
        else:
            changes[key] = value
    return changes, options


def _variant(base, point: dict, where: str):
    """``(vehicle, strategy options)`` of a design point: ``base`` modified and validated, an error
    prefixed by ``where`` (the spec, the variant and its parameters)."""
    changes, options = _changes(point)
    try:
        return (base.modified(changes) if changes else base), options
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def _describe(params: dict) -> str:
    return ", ".join(f"{k} = {_show(v)}" for k, v in params.items()) or "no parameters"     # (true, not True)


def _digest(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


def _resolve(spec, entry):
    """A vehicle or cycle entry: a packaged name as is, a path relative to the spec file."""
    path = spec.base_dir / entry
    return str(path) if not Path(entry).is_absolute() and path.exists() else entry


def build_strategy(spec, options, vehicle, where):
    """The strategy object of a variant, checked against its vehicle (None for a conventional truck)."""
    if not vehicle.is_hybrid or spec.model != "forward":
        return None
    cls = STRATEGY_NAMES[spec.strategy]
    opts = {**spec.strategy_options, **options}           # names and types checked by load_spec
    try:
        strategy = cls(**opts)
        if hasattr(strategy, "params"):
            strategy.params(vehicle)            # the window against the vehicle's battery
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    except TypeError as exc:
        raise InputError(f"{where}: strategy options: {exc}") from None
    return strategy


def expand(spec: SweepSpec, progress=None) -> tuple[list[Case], dict]:
    """``(cases, cycles)``: every case of ``spec`` (baseline cases first), each variant built and
    validated, and the schedules by their entry (a conventional design vehicle runs without a
    charge balance).

    Raises :class:`InputError` before any run for a schedule, vehicle, variant or strategy
    option that is not valid, naming the variant (its index and parameters) and the key."""
    points = design_points(spec)
    n_cases = len(points) * len(spec.vehicles) * len(spec.cycles)
    if n_cases > MAX_CASES:
        raise InputError(f"{spec.source}: {n_cases:,} runs: at most {MAX_CASES:,} per sweep (split it)")
    cycles = {}
    for entry in spec.cycles:
        try:
            cyc = load_cycle(_resolve(spec, entry))
        except InputError as exc:
            raise InputError(f"{spec.source}: [sweep] cycles \"{entry}\": {exc}") from None
        cycles[entry] = (cyc, _digest([cyc.time_s.tolist(), cyc.speed_m_s.tolist(), cyc.grade_rad.tolist()]))
    settings = {"model": spec.model, "charge_balance": spec.charge_balance, "dt_s": spec.dt_s,
                "strategy": [spec.strategy, spec.strategy_options]}
    baseline_cases, design_cases, baselines = [], [], {}
    shared = _baseline_parameters(spec)
    if spec.baseline is not None:
        baselines["vehicle"] = _load(spec, spec.baseline, "[sweep] baseline")
        baselines["points"] = {}
    for entry in spec.vehicles:
        base = _load(spec, entry, "[sweep] vehicles")
        if spec.baseline is not None:
            _check_baseline(spec, entry, base, baselines["vehicle"])
            if base.is_hybrid and spec.charge_balance == "none":
                warn_user(InputWarning(
                    f"{spec.source}: [sweep] charge_balance = false: the fuel saving of {entry} against "
                    f"{spec.baseline} includes the energy its pack gains or loses over the schedule (unpriced); "
                    "charge_balance = \"rate\" or true corrects it to zero (docs/SWEEPS.md section 3)"))
        base_digest = _digest(base.doc)
        for point in points:
            variant = len(design_cases) // len(spec.cycles)
            where = f"{spec.source}: variant {variant} ({_describe(point)}) of {entry}"
            veh, options = _variant(base, point, where)
            strategy = build_strategy(spec, options, veh, where)
            if spec.model == "forward":        # a period rounded to whole steps is said here, once (not by each run)
                step_counts(veh, strategy or default_strategy(veh), spec.dt_s or DEFAULT_DT_S, None)
            bkeys = {}
            if spec.baseline is not None:
                bparams = {p: v for p, v in point.items() if p in shared}
                bkeys = {entry_c: _baseline_case(spec, bparams, entry_c, cycles, baselines, baseline_cases)
                         for entry_c in spec.cycles}
            for entry_c in spec.cycles:
                ident = {"vehicle": base_digest, "params": point, "cycle": cycles[entry_c][1], **settings}
                rate = spec.charge_balance == "rate" and base.is_hybrid
                design_cases.append(Case(_digest(ident)[:20], "design", variant, entry, entry_c, point, veh,
                                         strategy, spec.model, spec.charge_balance if veh.is_hybrid else "none",
                                         spec.dt_s, bkeys.get(entry_c, ""), base if rate else None,
                                         f"{base_digest}:{cycles[entry_c][1]}" if rate else ""))
            if progress:
                progress(variant + 1)
    return baseline_cases + design_cases, {k: v[0] for k, v in cycles.items()}


def _load(spec, entry, where):
    try:
        return load_vehicle(_resolve(spec, entry))
    except InputError as exc:
        raise InputError(f"{spec.source}: {where} \"{entry}\": {exc}") from None


def _check_baseline(spec, entry, hybrid, baseline) -> None:
    """A hybrid built on a conventional vehicle (its file ``extends`` one) is measured against that
    vehicle: the baseline must be it or a file extending it (isasim choice, docs/SWEEPS.md section 1).
    Else ``fuel_saving_pct`` would compare two different trucks (a pickup hybrid against the HMMWV)."""
    conv = conventional_counterpart(hybrid)
    if conv is None or Path(conv.source).resolve() in {p.resolve() for p in source_files(baseline)}:
        return
    raise InputError(f"{spec.source}: [sweep] baseline \"{spec.baseline}\": vehicle \"{entry}\" is a hybrid built on "
                     f"{conv.name} ({conv.source}), so its fuel saving would be measured against another "
                     f"vehicle; expected baseline = \"{conv.name}\" (or a file extending it): put vehicles with "
                     "different conventional bases in separate specs")


def _baseline_parameters(spec) -> set:
    if spec.baseline_parameters is not None:
        return set(spec.baseline_parameters)
    return {p for p in spec.parameters if p.rpartition(".")[0] in SCHEMA and p not in NOT_ON_BASELINE}


def _baseline_case(spec, params, cycle_entry, cycles, baselines, out) -> str:
    """The id of the baseline case with these parameters on this schedule (built once)."""
    point = json.dumps(params, sort_keys=True)
    key = (point, cycle_entry)
    if key not in baselines:
        base, numbers = baselines["vehicle"], baselines["points"]
        variant = numbers.setdefault(point, len(numbers))
        veh, _ = _variant(base, params, f"{spec.source}: baseline {spec.baseline} ({_describe(params)})")
        ident = {"vehicle": _digest(base.doc), "params": params, "cycle": cycles[cycle_entry][1],
                 "model": spec.model, "dt_s": spec.dt_s, "role": "baseline"}
        case = Case(_digest(ident)[:20], "baseline", variant, spec.baseline, cycle_entry, params, veh,
                    None, spec.model, "none", spec.dt_s, "")
        baselines[key] = case.case_id
        out.append(case)
    return baselines[key]


def warm_cases(spec: SweepSpec) -> list[Case]:
    """A case of each base vehicle (and the baseline) as the spec runs it, unmodified: what a worker
    runs at rest to load the compiled kernels while the variants are still being validated (the
    kernel depends on the strategy and the model, not on the parameters)."""
    out = []
    for entry in spec.vehicles + ((spec.baseline,) if spec.baseline else ()):
        veh = _load(spec, entry, "[sweep] vehicles" if entry in spec.vehicles else "[sweep] baseline")
        strategy = build_strategy(spec, {}, veh, f"{spec.source}: {entry}") if entry in spec.vehicles else None
        out.append(Case("warm-up", "warm-up", -1, entry, "", {}, veh, strategy, spec.model))
    return out


def batch_size(spec: SweepSpec, n_cases: int) -> int:
    """Cases per batch: the spec's ``batch_size``, else about ``n / 32``, 1 to 100 (a function of the spec
    only, so that a rerun on another engine finds the same batches)."""
    if spec.batch_size is not None:
        return spec.batch_size
    return max(1, min(MAX_AUTO_BATCH, math.ceil(n_cases / AUTO_BATCHES)))


__all__ = ["SweepSpec", "Case", "load_spec", "design_points", "expand", "batch_size", "warm_cases"]
