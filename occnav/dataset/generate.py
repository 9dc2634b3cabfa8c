"""Running the generation: one world = one sequence (`generate_sequence`), and the whole
dataset (`generate_dataset`), in this process or `workers` processes (`occnav.parallel`: a
worker that dies is replaced and its world generated again)."""
from __future__ import annotations

import dataclasses
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from occnav import parallel
from occnav.dataset.config import DatasetConfig, DatasetSummary, SequenceTask, config_dict, validate
from occnav.dataset.frames import band_counts, distance_bands, make_lidar, scan_frame
from occnav.dataset.poses import sequence_poses
from occnav.dataset.splits import plan_sequences
from occnav.dataset.writer import write_frame, write_metadata, write_sequence_files
from occnav.errors import OccNavError
from occrwkv.data import io as kio
from occrwkv.data.accumulate import ROUTE_CELLS, write_route_cells


# ---------------------------------------------------------------------------------------
# one world = one sequence
def _stamp(task: SequenceTask, config: DatasetConfig) -> dict:
    return {"task": dataclasses.asdict(task), "config": config_dict(config)}


def _matching_stamp(stamp_path: Path, task: SequenceTask, config: DatasetConfig) -> dict | None:
    """The `generation.yaml` of a finished sequence of this task and config, else None."""
    if not stamp_path.is_file():
        return None
    old = yaml.safe_load(stamp_path.read_text()) or {}
    return old if {k: old.get(k) for k in ("task", "config")} == _stamp(task, config) else None


def _scan_sequence(spec, task: SequenceTask, config: DatasetConfig, poses: np.ndarray, seq_dir: Path,
                   progress=None, chains=None) -> tuple[list, list, int, np.ndarray]:
    """Scan and write every frame, and the route scans of `chains` when the config asks for
    them: (sensor poses, sensor heights, points, band counts)."""
    import pybullet as p

    from occnav.world.build import build_world

    step = config.ray_step_m or config.grid.voxel_m / 2
    lidar = make_lidar(config)
    cid = p.connect(p.DIRECT)
    try:
        built = build_world(spec, cid)
        sensor_poses, heights, n_points = [], [], 0
        bands = distance_bands(config.grid)
        counts = np.zeros((int(bands.max()) + 1, 2), dtype=np.int64)
        for k, pose in enumerate(poses):
            frame_rng = np.random.default_rng([task.world_seed, 2, k])
            fr = scan_frame(spec, cid, lidar, built.body_class, pose, config.grid, frame_rng, step)
            write_frame(seq_dir, k, fr)
            counts += band_counts(fr.invalid, bands)
            sensor_poses.append(fr.sensor_pose)
            heights.append(fr.sensor_height_m)
            n_points += len(fr.points)
            if progress is not None:
                progress(1)
        if config.route_scan_spacing_m:
            _scan_routes(spec, task, config, chains, cid, built.body_class, seq_dir)
    finally:
        p.disconnect(cid)
    return sensor_poses, heights, n_points, counts


def _scan_routes(spec, task: SequenceTask, config: DatasetConfig, chains, cid: int, body_class, seq_dir: Path) -> None:
    from occnav.dataset import route_scans as R
    from occnav.dataset.routes import route_map

    rmap = route_map(spec, config)
    lidar = R.make_route_lidar(config)
    voxel_m, z0_m = float(config.grid.voxel_m), float(config.grid.lims[2][0])
    rng = np.random.default_rng([task.world_seed, 3])   # not the frames' draws: they stay as they were
    cells, frames = [np.zeros((0, 3), np.int64)], [np.zeros(0, np.int64)]
    for route, arcs, ids in chains:
        rposes, owners = R.route_scan_poses(rmap, route, arcs, ids, config)
        c, f = R.scan_route_cells(cid, lidar, body_class, rposes, owners, voxel_m, z0_m, rng)
        cells.append(c)
        frames.append(f)
    write_route_cells(seq_dir, np.concatenate(cells), np.concatenate(frames), voxel_m, z0_m)


def generate_sequence(task: SequenceTask, config: DatasetConfig, out: Path, progress=None,
                      resume: bool = False) -> dict:
    """Generate and write one sequence; `progress(n)` is called as frames are done.

    The last file written is `generation.yaml` (task, config, counts); with `resume`, a
    sequence whose stamp matches is kept as it is (generation is deterministic)."""
    from occnav.world.generate import generate
    from occnav.world.spec import save_world

    seq_dir = kio.sequence_dir(out, task.name)
    stamp_path = seq_dir / "generation.yaml"
    old = _matching_stamp(stamp_path, task, config) if resume else None
    if old is not None:
        if progress is not None:
            progress(task.frames)
        return old["result"]
    stamp_path.unlink(missing_ok=True)
    for kind in ("velodyne", "labels", "voxels"):   # no stale frames of an earlier run
        if (seq_dir / kind).is_dir():
            shutil.rmtree(seq_dir / kind)
    (seq_dir / ROUTE_CELLS).unlink(missing_ok=True)
    spec = generate(task.family, task.world_seed)
    seq_dir.mkdir(parents=True, exist_ok=True)
    save_world(spec, seq_dir / "world.yaml")
    rng = np.random.default_rng([task.world_seed, 1])
    chains: list = []
    poses = sequence_poses(spec, config, task.frames, rng, chains=chains)
    sensor_poses, heights, n_points, counts = _scan_sequence(spec, task, config, poses, seq_dir, progress, chains)
    write_sequence_files(seq_dir, sensor_poses, heights)
    result = {"name": task.name, "frames": len(poses), "points": n_points,
              "flying": int(np.sum(poses[:, 2] > 0)), "bands": counts.tolist()}
    stamp_path.write_text(yaml.safe_dump({**_stamp(task, config), "result": result}, sort_keys=False))
    return result


# ---------------------------------------------------------------------------------------
# the whole dataset
def _sequence(job: tuple[SequenceTask, DatasetConfig, str, bool]) -> dict:
    """One world, here or in a worker. Progress goes out as (sequence, frames done in this try),
    a running total, so that a world generated again after its worker died is not counted twice."""
    task, config, out, resume = job
    done = 0

    def progress(n: int) -> None:
        nonlocal done
        done += n
        parallel.report((task.name, done))

    return generate_sequence(task, config, Path(out), progress=progress, resume=resume)


def _run_sequences(tasks: list[SequenceTask], config: DatasetConfig, out: Path, workers: int, resume: bool,
                   bar) -> list[dict]:
    """Every sequence, `workers` at a time (1: in this process); stops at the first that fails."""
    shown: dict[str, int] = {}   # frames on the bar per sequence: the most that any try reported

    def on_progress(item: tuple[str, int]) -> None:
        name, n = item
        if n > shown.get(name, 0):
            bar.update(n - shown.get(name, 0))
            shown[name] = n

    def on_result(i: int, result) -> None:
        if isinstance(result, parallel.Failed):
            task = tasks[i]
            if result.error is not None:
                raise result.error
            raise OccNavError(None, None, f"sequence {task.name} (world {task.family}:{task.world_seed}): its "
                                          f"worker process died {result.deaths} times (killed, out of memory "
                                          "or a crash); --resume keeps the sequences already written")

    jobs = [(t, config, str(out), resume) for t in tasks]
    return parallel.run(_sequence, jobs, workers if workers > 1 else 0, on_result=on_result,
                        on_progress=on_progress)


def generate_dataset(config: DatasetConfig, out, workers: int = 1, progress: bool = True,
                     resume: bool = False) -> DatasetSummary:
    """Generate every sequence of `config` under `out`, `workers` worlds at a time; `resume`
    keeps the sequences an interrupted run of the same config finished."""
    from tqdm import tqdm

    validate(config)
    out = Path(out)
    tasks = plan_sequences(config)
    total = sum(t.frames for t in tasks)
    t0 = time.perf_counter()
    with tqdm(total=total, unit="frame", desc="dataset", file=sys.stderr, disable=not progress,
              dynamic_ncols=True) as bar:
        results = _run_sequences(tasks, config, out, workers, resume, bar)
    summary = DatasetSummary(out=out, sequences=tasks, frames=sum(r["frames"] for r in results),
                             wall_s=time.perf_counter() - t0, bands=_sum_bands(results))
    write_metadata(config, tasks, out, results, summary)
    return summary


def _sum_bands(results: list[dict]) -> list[tuple[int, int]]:
    rows = [np.asarray(r["bands"], dtype=np.int64) for r in results if r.get("bands")]
    if not rows:
        return []
    total = np.zeros((max(len(r) for r in rows), 2), dtype=np.int64)
    for r in rows:
        total[:len(r)] += r
    return [(int(a), int(b)) for a, b in total]
