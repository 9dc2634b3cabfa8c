#!/usr/bin/env python
"""kill -9 during `occnav bench`, then `--resume`: are trials lost, are rows wrong? (issue 12)

    .venv/bin/python experiments/robustness/kill_resume.py [--out DIR] [--workers 2] [--json F]

Writes a tiny experiment into OUT (3 small hand-written worlds x perception none and oracle x
2 trials = 12 trials with a coarse, short trial config: about a minute with 2 workers) and runs
it three ways, each into its own folder with the same world paths (so the trial keys agree):

  ref          uninterrupted: the reference rows
  one-worker   kill -9 ONE pool worker process (a child of the bench process running
               multiprocessing's spawn_main; psutil if installed, else /proc) as soon as the
               first row is in trials.jsonl; the bench goes on to its end; then `--resume`
  whole-sweep  kill -9 the bench's whole process group (bench and workers) once
               --kill-at rows are written (default: half the reference's); then `--resume`

For the two kill scenarios it reports the exit code of every call, the rows in trials.jsonl,
the error rows, the trials lost (reference keys missing from the final file), keys with more
than one row, and whether every row's (status, movement_time_s, energy_j) equals the
reference's row of the same key. Exit status 1 when a trial was lost, a final row is an
error or differs from the reference, or the final call (`--resume`) exited non-zero.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
COMPARED = ("status", "movement_time_s", "energy_j")

WORLDS = {
    "kr-pillar": """name: kr-pillar
bounds: [-6, -4, 6, 4]
start: [-5.0, 0.0]
goal: [5.0, 0.0]
objects:
  - {shape: box, class: building, center: [0.0, 0.0, 1.0], size: [0.4, 3.0, 2.0]}
  - {shape: cylinder, class: trunk, center: [2.5, 1.5, 1.0], radius: 0.3, height: 2.0}
""",
    "kr-gap": """name: kr-gap
bounds: [-6, -4, 6, 4]
start: [-5.0, -2.0]
goal: [5.0, 2.0]
objects:
  - {shape: box, class: building, center: [0.0, -2.4, 1.5], size: [0.3, 3.2, 3.0]}
  - {shape: box, class: building, center: [0.0, 2.4, 1.5], size: [0.3, 3.2, 3.0]}
  - {shape: box, class: car, center: [-2.5, 0.5, 0.75], size: [1.8, 0.9, 1.5]}
""",
    "kr-lowwall": """name: kr-lowwall
bounds: [-5, -3, 5, 3]
start: [-4.0, 0.0]
goal: [4.0, 0.0]
objects:
  - {shape: box, class: fence, center: [0.0, 0.0, 0.4], size: [0.3, 6.0, 0.8]}
  - {shape: sphere, class: vegetation, center: [2.0, -1.5, 0.6], radius: 0.6}
""",
}
TRIAL = ("{lidar_h_res: 120, lidar_rate_hz: 5.0, time_limit_s: 30.0, planner_iterations: 200, "
         "perception_period_s: 1.0}")


# ---------------------------------------------------------------- processes ----------
def children(pid: int) -> list[tuple[int, str]]:
    """(pid, command line) of the direct children of pid."""
    try:
        import psutil

        return [(c.pid, " ".join(c.cmdline())) for c in psutil.Process(pid).children()]
    except ImportError:
        pass
    except Exception:  # the process is gone
        return []
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            if ppid == pid:
                out.append((int(d.name), (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")))
        except (OSError, ValueError, IndexError):
            continue
    return sorted(out)


def pool_workers(pid: int) -> list[int]:
    """The multiprocessing spawn workers of pid (not its resource tracker)."""
    return [p for p, cmd in children(pid) if "spawn_main" in cmd]


def running_key(pid: int) -> str | None:
    """The trial a bench pool worker last started: occnav.bench notes it in
    $TMPDIR/occnav-running-*/<pid> (only used to prefer a busy worker and to say which)."""
    for f in Path(tempfile.gettempdir()).glob(f"occnav-running-*/{pid}"):
        try:
            return f.read_text(encoding="utf-8")
        except OSError:
            pass
    return None


def stale_marks(base: Path) -> list[Path]:
    """$TMPDIR/occnav-running-* folders (occnav.bench's notes of running trials) that name a
    trial of this run's worlds: a bench killed with -9 cannot remove its folder."""
    out = []
    for d in Path(tempfile.gettempdir()).glob("occnav-running-*"):
        try:
            if any(str(base) in f.read_text(encoding="utf-8", errors="replace") for f in d.iterdir()):
                out.append(d)
        except OSError:
            pass
    return out


def count_rows(path: Path) -> int:
    try:
        with open(path, "rb") as f:
            return sum(1 for line in f if line.endswith(b"\n") and line.strip())
    except FileNotFoundError:
        return 0


def start_bench(occnav: str, exp: Path, out: Path, workers: int, resume: bool, log: Path) -> subprocess.Popen:
    cmd = [occnav, "bench", str(exp), "--out", str(out), "--workers", str(workers), "--no-plots", "--no-progress"]
    if resume:
        cmd.append("--resume")
    f = open(log, "a")
    f.write(f"$ {' '.join(cmd)}\n")
    f.flush()
    return subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                            start_new_session=True)  # its own process group: a kill -9 takes it all


def wait(p: subprocess.Popen, timeout: float) -> int | str:
    try:
        return p.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
        return "timeout"


def wait_rows(p: subprocess.Popen, jsonl: Path, n: int, timeout: float) -> bool:
    """True once jsonl holds n rows while p still runs; False if p ended first."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if p.poll() is not None:
            return False
        if count_rows(jsonl) >= n:
            return True
        time.sleep(0.1)
    return False


# ---------------------------------------------------------------- rows ---------------
def read_rows(path: Path) -> tuple[list[dict], int]:
    """(row dicts, unreadable lines)."""
    rows, bad = [], 0
    if not path.is_file():
        return rows, bad
    for line in path.read_text(errors="replace").splitlines():
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            bad += 1
            continue
        if isinstance(row, dict):
            rows.append(row)
        else:
            bad += 1
    return rows, bad


def last_by_key(rows: list[dict]) -> dict[str, dict]:
    out = {}
    for r in rows:
        out[r.get("key")] = r
    return out


def compare(final: Path, ref: dict[str, dict]) -> dict:
    rows, bad = read_rows(final)
    last = last_by_key(rows)
    keys = [r.get("key") for r in rows]
    differ = [r.get("key") for r in rows if r.get("key") in ref
              and tuple(r.get(k) for k in COMPARED) != tuple(ref[r.get("key")].get(k) for k in COMPARED)]
    return {
        "rows": len(rows), "unreadable_lines": bad,
        "error_rows": sum(r.get("status") == "error" for r in rows),
        "final_error_rows": sum(r.get("status") == "error" for r in last.values()),
        "lost": sorted(set(ref) - set(last)),
        "extra_keys": sorted(set(last) - set(ref), key=str),
        "keys_with_several_rows": sorted({k for k in keys if keys.count(k) > 1}, key=str),
        "rows_differing_from_ref": differ,
        "all_rows_equal_ref": not differ and not (set(last) - set(ref)),
    }


# ---------------------------------------------------------------- scenarios ----------
def scenario_one_worker(occnav, exp, base: Path, workers, timeout) -> dict:
    out, log = base / "one-worker", base / "one-worker.log"
    info: dict = {"calls": []}
    p = start_bench(occnav, exp, out, workers, False, log)
    if wait_rows(p, out / "trials.jsonl", 1, timeout):
        victims: list[int] = []
        for _ in range(50):  # the workers exist once a row is written; retry briefly anyway
            victims = pool_workers(p.pid)
            if victims:
                break
            time.sleep(0.1)
        if victims:
            written = {r.get("key") for r in read_rows(out / "trials.jsonl")[0]}
            busy = [(v, running_key(v)) for v in victims]
            busy = [(v, k) for v, k in busy if k and k not in written]
            victim, key = busy[0] if busy else (victims[0], None)
            os.kill(victim, signal.SIGKILL)
            what = f"running {key}" if key else "no running trial seen"
            info["killed"] = (f"worker pid {victim} of {len(victims)} ({what}), "
                              f"at {count_rows(out / 'trials.jsonl')} rows")
        else:
            info["killed"] = "no pool worker found"
    else:
        info["killed"] = "the bench ended before its first row"
    info["calls"].append(("bench", wait(p, timeout)))
    info["rows_before_resume"] = count_rows(out / "trials.jsonl")
    info["errors_before_resume"] = sum(r.get("status") == "error" for r in read_rows(out / "trials.jsonl")[0])
    info["calls"].append(("bench --resume", wait(start_bench(occnav, exp, out, workers, True, log), timeout)))
    return info


def scenario_whole(occnav, exp, base: Path, workers, timeout, kill_at: int) -> dict:
    out, log = base / "whole-sweep", base / "whole-sweep.log"
    info: dict = {"calls": []}
    p = start_bench(occnav, exp, out, workers, False, log)
    if wait_rows(p, out / "trials.jsonl", kill_at, timeout):
        n_workers = len(pool_workers(p.pid))
        os.killpg(p.pid, signal.SIGKILL)
        info["killed"] = f"process group {p.pid} (bench + {n_workers} workers), at {count_rows(out / 'trials.jsonl')} rows"
    else:
        info["killed"] = "the bench ended before the kill"
    info["calls"].append(("bench", wait(p, timeout)))
    time.sleep(0.5)
    left = [pid for pid, _ in children(p.pid)]
    if left:
        info["left_running"] = left
    info["rows_before_resume"] = count_rows(out / "trials.jsonl")
    info["errors_before_resume"] = sum(r.get("status") == "error" for r in read_rows(out / "trials.jsonl")[0])
    info["calls"].append(("bench --resume", wait(start_bench(occnav, exp, out, workers, True, log), timeout)))
    stale = stale_marks(base)
    info["stale_marks_dirs"] = [str(d) for d in stale]
    for d in stale:  # left by the killed bench; removed so that runs do not pile them up
        shutil.rmtree(d, ignore_errors=True)
    return info


def write_inputs(base: Path, n_worlds: int, trials: int, perception: list[str]) -> Path:
    wd = base / "worlds"
    wd.mkdir(parents=True, exist_ok=True)
    files = []
    for name, text in list(WORLDS.items())[:n_worlds]:
        (wd / f"{name}.yaml").write_text(text)
        files.append(str(wd / f"{name}.yaml"))
    exp = base / "kill_resume.yaml"
    exp.write_text(f"name: kill-resume\nworlds:\n  files: [{', '.join(files)}]\n"
                   f"perception: [{', '.join(perception)}]\ntrials_per_world: {trials}\nseed: 0\n"
                   f"trial: {TRIAL}\n")
    return exp


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, help="working folder (default: a new temp folder, kept)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--worlds", type=int, default=3, choices=(1, 2, 3), help="how many of the 3 worlds")
    ap.add_argument("--trials", type=int, default=2, help="trials (seeds) per world and module")
    ap.add_argument("--perception", default="none,oracle")
    ap.add_argument("--kill-at", type=int, help="rows written before the whole-sweep kill (default: half)")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per bench call")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--occnav", default=None, help="the occnav executable (default: .venv/bin/occnav)")
    a = ap.parse_args(argv)
    if a.workers < 2:
        ap.error("--workers must be >= 2 (a pool whose worker can die)")

    occnav = a.occnav or str(ROOT / ".venv" / "bin" / "occnav")
    if not Path(occnav).exists():
        occnav = shutil.which("occnav") or occnav
    base = a.out or Path(tempfile.mkdtemp(prefix="occnav-kill-resume-"))
    for d in ("ref", "one-worker", "whole-sweep"):
        if (base / d).exists():
            shutil.rmtree(base / d)
    for f in base.glob("*.log"):
        f.unlink()
    exp = write_inputs(base, a.worlds, a.trials, [p.strip() for p in a.perception.split(",") if p.strip()])
    print(f"folder {base}; experiment {exp}", flush=True)

    t0 = time.monotonic()
    ref_rc = wait(start_bench(occnav, exp, base / "ref", a.workers, False, base / "ref.log"), a.timeout)
    ref_rows, _ = read_rows(base / "ref" / "trials.jsonl")
    ref = last_by_key(ref_rows)
    ref_errors = sum(r.get("status") == "error" for r in ref.values())
    print(f"ref: exit {ref_rc}, {len(ref_rows)} rows, {ref_errors} error rows, {time.monotonic() - t0:.0f} s", flush=True)
    if not ref:
        print("the reference run wrote no rows; see ref.log", file=sys.stderr)
        return 2
    kill_at = a.kill_at or max(1, len(ref) // 2)

    results = {}
    for name, fn in (("one-worker", lambda: scenario_one_worker(occnav, exp, base, a.workers, a.timeout)),
                     ("whole-sweep", lambda: scenario_whole(occnav, exp, base, a.workers, a.timeout, kill_at))):
        t = time.monotonic()
        info = fn()
        info.update(compare(base / name / "trials.jsonl", ref))
        info["seconds"] = round(time.monotonic() - t, 1)
        results[name] = info
        print(f"{name}: {info['killed']}; {info['seconds']:.0f} s", flush=True)

    print()
    hdr = ("scenario", "exit codes", "rows", "error rows", "trials lost", "same rows as ref")
    table = [("ref (no kill)", str(ref_rc), str(len(ref_rows)), str(ref_errors), "-", "-")]
    for name, r in results.items():
        codes = " -> ".join(f"{c}" for _, c in r["calls"])
        rows = f"{r['rows_before_resume']} -> {r['rows']}"
        errs = f"{r['errors_before_resume']} -> {r['error_rows']} (final {r['final_error_rows']})"
        same = "yes" if r["all_rows_equal_ref"] else f"no ({len(r['rows_differing_from_ref'])} differ)"
        table.append((f"kill -9 {name}, then --resume", codes, rows, errs, str(len(r["lost"])), same))
    widths = [max(len(row[i]) for row in table + [hdr]) for i in range(len(hdr))]
    for row in [hdr, tuple("-" * w for w in widths)] + table:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths)))
    print("\n(rows / error rows: before -> after --resume; exit codes: the interrupted bench -> --resume;"
          " -9: killed)")
    for name, r in results.items():
        extra = [f"killed {r['killed']}"]
        if r["keys_with_several_rows"]:
            extra.append(f"{len(r['keys_with_several_rows'])} keys with several rows")
        if r["unreadable_lines"]:
            extra.append(f"{r['unreadable_lines']} unreadable lines")
        if r.get("stale_marks_dirs"):
            extra.append(f"{len(r['stale_marks_dirs'])} $TMPDIR/occnav-running-* folders left by the kill (removed)")
        if r.get("left_running"):
            extra.append(f"processes left running: {r['left_running']}")
        if name == "whole-sweep" and r["rows_before_resume"] >= len(ref):
            extra.append("every row was written before the kill landed: nothing was left to lose "
                         "(use a larger sweep or a smaller --kill-at)")
        if r["lost"]:
            extra.append(f"lost: {', '.join(map(str, r['lost'][:3]))}")
        print(f"{name}: " + "; ".join(extra))

    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({"folder": str(base), "ref": {"exit": ref_rc, "rows": len(ref_rows),
                                                                    "error_rows": ref_errors},
                                      "scenarios": results}, indent=1, default=str))
    bad = any(r["lost"] or r["final_error_rows"] or not r["all_rows_equal_ref"] or r["calls"][-1][1] != 0
              for r in results.values())
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
