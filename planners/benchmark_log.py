"""OMPL benchmark log files: the text format `ompl::tools::Benchmark::saveResultsToFile` writes
and `ompl_benchmark_statistics LOG -d DB` turns into the SQLite database Planner Arena opens
(grammar: OMPL's doc/markdown/benchmark.md, "The benchmark logfile format"). numpy + stdlib.

One file holds one experiment: a preamble (version, `Experiment NAME`, `N experiment
properties`, `Running on HOST`, `Starting at DATE`, the setup and cpuinfo `<<<| ... |>>>`
blocks, random seed, time and memory limit per run, runs per planner, total time, enums, `N
planners`) and per planner its name, `N common properties` (`name = value`), `N properties for
each run` (`name TYPE`), `N runs` and one row per run (every value followed by `; `), closed by
a `.` line. Run property types: REAL, INTEGER, BOOLEAN (0/1) and ENUM (an index into an enum
declared in the preamble); a missing value (None, NaN, inf) is written empty, which the parser
stores as NULL. The parser keeps only the last word of the experiment name and host and glues
the words of an experiment property name together, so those take no spaces here.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

RUN_TYPES = ("REAL", "INTEGER", "BOOLEAN", "ENUM")
EXPERIMENT_TYPES = ("REAL", "INTEGER", "BOOLEAN")

# The per-run properties of a `PlanResult` (`plan_run_properties`), in OMPL's names where OMPL has one.
PLAN_RUN_PROPERTIES = (
    ("time", "REAL"),                    # planning time (s), as OMPL's `time`
    ("solved", "BOOLEAN"),
    ("solution length", "REAL"),         # m, of the final path
    ("solution segments", "INTEGER"),
    ("energy", "REAL"),                  # J, of the timed path
    ("movement time", "REAL"),           # s, of the timed path
    ("iterations", "INTEGER"),
    ("deadline hit", "BOOLEAN"),         # the wall-clock safety net cut the search
)


@dataclass
class PlannerData:
    name: str
    properties: list[tuple[str, str]]            # (name, type) of each run value
    runs: list[list] = field(default_factory=list)
    common: dict[str, object] = field(default_factory=dict)   # the planner's settings


@dataclass
class Experiment:
    name: str
    planners: list[PlannerData]
    host: str = "localhost"
    date: str = "1970-01-01 00:00:00"
    setup: str = ""
    cpuinfo: str | None = None
    seed: int = 0
    time_limit_s: float = 0.0
    memory_limit_mb: float = 0.0     # 0: not limited
    total_time_s: float = 0.0
    version: tuple[str, str] = ("OccNav", "0.1.0")
    properties: dict[str, tuple[str, object]] = field(default_factory=dict)   # name -> (type, value)
    enums: dict[str, list[str]] = field(default_factory=dict)                 # name -> value names


def _word(text: str, what: str) -> str:
    text = str(text)
    if not text or any(c.isspace() for c in text) or ";" in text or "|" in text:
        raise ValueError(f"{what} {text!r}: one word without ';' or '|' expected")
    return text


_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _column(name: str, what: str, spaces: bool) -> str:
    """A property name the parser turns into an SQL column (words joined by '_')."""
    words = str(name).split(" ") if spaces else [str(name)]
    if not all(_IDENT.fullmatch(w) for w in words):
        raise ValueError(f"{what} {name!r}: letters, digits and '_'{' (words separated by one space)' if spaces else ''}"
                         " expected")
    return str(name)


def _line(text, what: str) -> str:
    text = str(text)
    if "\n" in text or "; " in text or not text.strip():
        raise ValueError(f"{what} {text!r}: one non-empty line without '; ' expected")
    return text


def format_value(value, kind: str) -> str:
    """A run value as the log holds it ('' when missing)."""
    if value is None:
        return ""
    if kind == "BOOLEAN":
        return "1" if bool(value) else "0"
    if kind in ("INTEGER", "ENUM"):
        return str(int(value))
    v = float(value)
    return repr(v) if math.isfinite(v) else ""


def _block(text: str) -> list[str]:
    body = [ln for ln in str(text).splitlines() if not ln.startswith(("<<<|", "|>>>"))]
    return ["<<<|", *body, "|>>>"]


def format_log(exp: Experiment) -> str:
    """The log text of one experiment (raises ValueError on what the parser would misread)."""
    out = [f"{_word(exp.version[0], 'library')} version {_word(exp.version[1], 'version')}",
           f"Experiment {_word(exp.name, 'experiment name')}"]
    if exp.properties:
        out.append(f"{len(exp.properties)} experiment properties")
        for name, (kind, value) in exp.properties.items():
            if kind not in EXPERIMENT_TYPES:
                raise ValueError(f"experiment property {name!r}: type {kind!r} is none of {EXPERIMENT_TYPES}")
            text = format_value(value, kind)
            out.append(f"{_column(name, 'experiment property', False)} {kind} = {text or 'nan'}")
    out += [f"Running on {_word(exp.host, 'host')}", f"Starting at {_line(exp.date, 'date')}", *_block(exp.setup)]
    if exp.cpuinfo is not None:
        out += _block(exp.cpuinfo)
    runs = {len(p.runs) for p in exp.planners}
    out += [f"{int(exp.seed)} is the random seed", f"{float(exp.time_limit_s)!r} seconds per run",
            f"{float(exp.memory_limit_mb)!r} MB per run"]
    if len(runs) == 1:
        out.append(f"{runs.pop()} runs per planner")
    out.append(f"{float(exp.total_time_s)!r} seconds spent to collect the data")
    if exp.enums:
        out.append(f"{len(exp.enums)} enum type")
        for name, values in exp.enums.items():
            if any("|" in str(v) for v in values):
                raise ValueError(f"enum {name!r}: a value holds '|'")
            out.append("|".join([_column(name, "enum name", False), *(_line(v, "enum value") for v in values)]))
    out.append(f"{len(exp.planners)} planners")
    for p in exp.planners:
        out += _planner_lines(p, exp.enums)
    return "\n".join(out) + "\n"


def _planner_lines(p: PlannerData, enums: dict[str, list[str]]) -> list[str]:
    out = [_line(p.name, "planner name"), f"{len(p.common)} common properties"]
    out += [f"{_line(k, 'common property')} = {_line(v, 'common property value')}" for k, v in p.common.items()]
    out.append(f"{len(p.properties)} properties for each run")
    for name, kind in p.properties:
        if kind not in RUN_TYPES:
            raise ValueError(f"run property {name!r}: type {kind!r} is none of {RUN_TYPES}")
        if kind == "ENUM" and name.replace(" ", "_") not in enums:
            raise ValueError(f"run property {name!r}: no enum of that name in the preamble")
        out.append(f"{_column(name, 'run property', True)} {kind}")
    out.append(f"{len(p.runs)} runs")
    for run in p.runs:
        if len(run) != len(p.properties):
            raise ValueError(f"planner {p.name}: a run has {len(run)} values for {len(p.properties)} properties")
        out.append("".join(f"{format_value(v, k)}; " for v, (_, k) in zip(run, p.properties)))
    out.append(".")
    return out


def write_log(path, exp: Experiment) -> Path:
    path = Path(path)
    text = format_log(exp)     # before touching the file
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def plan_run_values(result) -> list:
    """The `PLAN_RUN_PROPERTIES` of one `PlanResult` (duck-typed); a failed run has no
    solution length, segments, energy or movement time (empty, NULL in the database)."""
    ok = bool(result.success)
    segments = max(len(np.asarray(result.waypoints)) - 1, 0)
    return [result.planning_time_s, ok, result.length_m if ok else None, segments if ok else None,
            result.energy_j if ok else None, result.time_s if ok else None, int(result.iterations),
            bool(result.deadline_hit)]


def read_log(text: str) -> dict:
    """Parse a log back (this module's own check, not the official parser): the preamble lines
    by their keywords and per planner its common properties, property names and typed runs."""
    lines = text.splitlines()
    if lines[-1] != ".":
        raise ValueError("a log ends with a '.' line")
    out: dict = {"enums": {}, "properties": {}, "planners": {}}
    i = 0

    def take() -> str:
        nonlocal i
        i += 1
        return lines[i - 1]

    def block() -> str:
        if take() != "<<<|":
            raise ValueError(f"line {i}: '<<<|' expected")
        body = []
        while (ln := take()) != "|>>>":
            body.append(ln)
        return "\n".join(body)

    lib, _, version = take().partition(" version ")
    out["version"] = (lib, version)
    out["name"] = take().removeprefix("Experiment ")
    if lines[i].endswith(" experiment properties"):
        for _ in range(int(take().split()[0])):
            left, value = take().split(" = ")
            name, kind = left.split(" ")
            out["properties"][name] = (kind, value)
    out["host"] = take().removeprefix("Running on ")
    out["date"] = take().removeprefix("Starting at ")
    out["setup"] = block()
    out["cpuinfo"] = block() if lines[i] == "<<<|" else None
    out["seed"] = int(take().split()[0])
    out["time_limit_s"] = float(take().removesuffix(" seconds per run"))
    out["memory_limit_mb"] = float(take().removesuffix(" MB per run"))
    if lines[i].endswith(" runs per planner"):
        out["runs_per_planner"] = int(take().split()[0])
    out["total_time_s"] = float(take().removesuffix(" seconds spent to collect the data"))
    if lines[i].endswith(" enum type"):
        for _ in range(int(take().split()[0])):
            name, *values = take().split("|")
            out["enums"][name] = values
    for _ in range(int(take().removesuffix(" planners"))):
        name = take()
        common = dict(take().split(" = ", 1) for _ in range(int(take().split()[0])))
        props = [tuple(take().rsplit(" ", 1)) for _ in range(int(take().split()[0]))]
        runs = []
        for _ in range(int(take().split()[0])):
            row = take()
            if not row.endswith("; "):
                raise ValueError(f"line {i}: a run row ends with '; '")
            cells = row.split("; ")[:-1]
            runs.append([_parse(c, k) for c, (_, k) in zip(cells, props, strict=True)])
        if take() != ".":
            raise ValueError(f"line {i}: '.' expected after the runs of {name}")
        out["planners"][name] = {"common": common, "properties": props, "runs": runs}
    if i != len(lines):
        raise ValueError(f"line {i + 1}: text after the last planner")
    return out


def _parse(cell: str, kind: str):
    if cell in ("", "nan", "inf"):
        return None
    if kind == "BOOLEAN":
        return cell == "1"
    return int(cell) if kind in ("INTEGER", "ENUM") else float(cell)
