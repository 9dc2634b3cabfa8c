"""`TrialConfig`: every setting of a trial (the `trial:` mapping of an experiment file)."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from occnav.configio import check_types, load_dataclass, read_yaml
from occnav.errors import ConfigError
from occnav.mapping import MapConfig

STALL_RECOVERY_UNTIL = ("start", "best", "landed")   # when a stall recovery ends (occnav.trial.stall)

LANDING_CLEAR_FROM = ("air", "anywhere")   # TrialConfig.landing_clear_from


@dataclass(frozen=True)
class TrialConfig:
    lidar: str = "VLP16"                 # preset in occnav.lidar
    lidar_h_res: int | None = None       # override the preset's azimuth steps (coarser = faster)
    lidar_range_m: float | None = None   # override the preset's max range
    lidar_noise_std_m: float = 0.0
    lidar_threads: int = 1               # pybullet rayTestBatch threads (1 inside a pool)
    lidar_rate_hz: float = 10.0
    # Perception input: a scan at the preset's full azimuth resolution over the half revolution
    # facing the grid (what `occnav dataset` trains on), cast at each perception tick for
    # modules that read their input; True: the regular mapping scan instead.
    perception_uses_map_scan: bool = False
    perception_period_s: float = 0.5
    replan_period_s: float = 1.0
    control_dt_s: float = 0.05
    goal_tolerance_m: float = 0.5
    time_limit_s: float = 120.0          # sim s; `none` may explore along a 20 m wall first
    max_planning_failures: int = 5
    retry_s: float = 0.2
    planner: str | None = None           # None: the planners package's measured default
    # a wall-clock safety net per plan, not a budget: plans are bounded by iterations, so a
    # trial's row is the same on any machine; a plan the net cut is counted in the row
    # (`planner_deadline_hits`), the sign that a row may not reproduce
    planner_time_budget_s: float = 30.0
    planner_iterations: int | None = None
    unknown_policy: str = "optimistic"
    flight_ceiling_m: float = 2.6        # highest bottom-of-body height the planner may use
    planning_margin_m: float = 0.1       # added to the robot radius for planning (tracking error)
    # a periodic replan replaces a still-valid path only if it saves this fraction of the
    # remaining path's energy: sampling planners return a different route each call, and
    # switching every second makes the robot dither between them
    replan_improvement: float = 0.05
    # the world ends at its bounds: the planner map's outer ring of voxels is an obstacle, so
    # that no optimistic (unknown = free) route squeezes past a wall's end along the map edge
    fence_world_bounds: bool = True
    # a new path that leaves the robot's current direction of motion by more than this angle
    # starts from the robot's braking point instead (the straight stop along its velocity is
    # prepended): a moving robot cannot follow a path from rest at its current position, and
    # its overshoot would cross space the planner never checked
    brake_turn_deg: float = 30.0
    # the path's clock slows while the robot is farther than half of this from its reference
    # and stops at this lag (m; None: the reference runs on in sim time): a robot turning in
    # place after a reversal fell 1.1 m behind and then cut straight across to the reference
    # into a pole (wall-pillars:1300028). 2 x planning_margin_m: at a right-angle corner the
    # straight line to a reference at most L ahead leaves the path by at most L / 2, the margin.
    # Chosen against None on the validation worlds by a rule written before the run (README)
    track_max_lag_m: float | None = 0.2
    # a landing's descent keeps clear of unknown voxels within this distance of observed occupied
    # ones (m; None: off): the planner moves the landing to the cheapest nearby point with a clear
    # vertical descent (planners.grid.landing_blocked, planners.postprocess.guard_landings). Two
    # landings hit the unobserved top corners of boxes the map held part of (wall-pillars:1300000
    # seed 1, 0.09 m from the box's edge). 0.3: face and edge neighbours (a box's unseen top edge
    # sits one voxel up and one across from the highest voxel of its side a scan hit). Chosen
    # against None on the validation worlds, both trial seeds, by a rule written before the run
    # (README; 0.4 was stopped on the way: it cost energy in the boxes behind the walls)
    landing_guard_m: float | None = 0.3
    # with the guard: a landing whose column holds unknown voxels first moves to one the scans saw
    # free all the way down (nearest ring up to 2 m, then along the path; planners.api.PlanRequest.
    # landing_observed): a box met only by the LiDAR's blind cone gives the guard nothing to grow
    # from. Chosen against False on the validation worlds, both trial seeds, by rule 8 (README)
    landing_observed: bool = True
    escape_radius_m: float = 1.0         # start inside the inflated map: plan from the nearest valid point
    # >= robot radius + planning margin + one voxel (the inflation reach) + half a voxel diagonal:
    # a cleared disc smaller than that still lets an inflated prediction cover the goal cell
    prediction_clear_radius_m: float = 0.8
    # Fusion of predictions into the planner's map (see occnav/trial/perceiving.py):
    # a predicted voxel enters only if the module's p(obstacle) reaches this; None: the
    # module's own threshold (a shipped network's, chosen on validation frames), 0: every
    # voxel its labels mark. Modules without probabilities (oracle, user modules) are not gated.
    prediction_min_confidence: float | None = None
    # ... and only once the gate passed it in this many consecutive perception cycles (1: at
    # once): a network's voxel that flickers between cycles would invalidate the path each time
    # it comes back. Modules with a confidence threshold only (the oracle's labels do not flicker). 2: chosen on the
    # validation worlds against 1 by a rule written before the run (README)
    prediction_persistence: int = 2
    # Gated predictions only near what the module's input saw (None: off): a voxel enters only in
    # a column closer than this many voxels of the module's grid to a column where its input holds
    # an obstacle above the ground layer (`occrwkv.fusion.seen_distance`). The gate's own
    # criterion, an added voxel right at least half the time, holds only there: on validation
    # frames at the shipped gate the added voxels are right 58 % of the time in the seen columns,
    # 50 % one voxel out, 37 % 2-4 voxels out, 29 % and 19 % farther
    # (docs/results/fusion_occrwkv_s16.txt), and false obstacles cost energy
    prediction_near_seen_voxels: float | None = None
    # ... and per class (None: off): {class name: voxels} for the gated voxels of that class (the
    # most likely obstacle class, as the gate labels it); the other classes take
    # `prediction_near_seen_voxels` (or no limit). The gate's criterion cell by cell: the
    # distance out to which a class's added voxels are right at least half the time ring by ring
    # (`experiments/ring_counts.py --by-class`): cars' hidden sides are right 54-59 % of the time out
    # to 8 voxels, vegetation's only in the seen columns (58 %, then 46 %). A class given null: no limit
    prediction_near_seen_class_voxels: dict[str, float | None] | None = None
    # A tracked path's far blocks by gated predictions alone (None: off): the map's predicted
    # voxels invalidate the path only within this many seconds ahead on the path's own clock; the
    # observed voxels still invalidate it anywhere. A network's far voxels are re-predicted every
    # cycle and move as they are: in the stall of rule 16 (forest:1300030, seed 2) 45 of the 71
    # invalidations were by 1-3 predicted voxels 6-18 m ahead, each forcing a new route, and the
    # robot turned back and forth for 40 s. A block met later still costs a replan then; farther
    # ones weigh in the periodic replans, which replace the path if that saves energy
    prediction_invalidate_within_s: float | None = None
    # A price on likely obstacles (occnav/trial/replanning.py, planners/risk.py): a network's voxel
    # whose p(obstacle) reaches this floor but not the gate (in `prediction_persistence`
    # consecutive cycles, like the gate's; it then stays until the scans observe it) blocks nothing,
    # but each metre a route drives within its reach (the body's inflation) is priced at p x
    # `prediction_risk_j_per_m`, and the price decides only between driving and flying: a plan that
    # flies over what the likely voxels would block replaces a drive-only one when its energy is
    # below the drive's energy plus that price. A wall's hidden extent is never precise enough for
    # the gate, yet a route along it is often cut, and the longer it runs beside it the more surely.
    # None: off (the floor must lie below the module's gate; for modules without one it is off)
    prediction_risk_min_confidence: float | None = None
    prediction_risk_j_per_m: float = 0.0
    # ... and the hop it buys must be a shortcut: True takes a cautious plan only when its first
    # take-off lies no farther from the goal (in the plane, give or take the inflation's reach)
    # than the robot stands. Without it (rule 12c)
    # a corridor's cautious plan drove the robot 10 m back towards the start to hop there, and the
    # trial timed out; the hops that paid in wall-pillars all took off nearer the goal
    prediction_risk_hop_ahead: bool = False
    # Landings on a network's word (off: None): with `observed_landings`, a voxel the scans never
    # saw whose p(obstacle) stays below this in `prediction_persistence` consecutive cycles counts
    # as seen free for the descent a landing prefers (`planners.PlanRequest.landing_clear`). The
    # observed-landing rule moves a landing off the columns no ray went down, often metres on
    # past the wall just hopped; a network that is sure a column is clear is right there 95-99.5 %
    # of the time on validation frames at 0.1 (docs/results/clear_ground.txt). Gated modules only;
    # without the observed-landing rule it does nothing
    landing_clear_max_p: float | None = None
    # ... for which plans: "air", those made while airborne (where to land a hop already flown;
    # whether to hop is decided as without it), or "anywhere" (rule 13a: every plan, so that
    # cheaper landings also made hops win on the ground, and then lose again when the next
    # window withdrew the word: drive-only corridors turned back and forth)
    landing_clear_from: str = "air"
    # when the completed map has no path, plan on the observed map (and count it in the row)
    # instead of failing: a hallucinated wall may slow a trial, never end it
    fallback_to_observed: bool = True
    # while on such a fallback path, retry the completed map this often (not every cycle)
    fallback_retry_s: float = 3.0
    # stall recovery (occnav/trial/stall.py): after this many sim s without coming
    # `stall_progress_m` closer to the goal, plans price driving at 0.9x flying until the robot
    # has landed that much closer; None: off (plans always use the robot's energy model).
    # 30 s (a quarter of the time limit, fixed before it was tried): chosen on the validation
    # worlds against off by a rule written before the run (README)
    stall_recovery_s: float | None = 30.0
    stall_progress_m: float = 1.0
    # when a recovery ends, on the ground `stall_progress_m` closer than: "start" (as before) where
    # it began; "best" the best distance before the stall; "landed" where it began if it has flown
    # since, else that best. Why not "start": a recovery's first plan often drives toward its
    # take-off point, so it ended after a metre or two on the ground, before any flight, and the
    # trial went back to the drive routes that had trapped it (forest:1300006 seed 3: two
    # recoveries of 3.5 s and 1.4 s, no take-off, a timeout; README, rules 22 and 23)
    stall_recovery_until: str = "start"
    latency_mode: bool = False
    robot: str | None = None             # robot YAML; None: occnav/configs/robot.yaml
    map: MapConfig = field(default_factory=MapConfig)
    trajectory_dt_s: float = 0.5         # decimation of the trajectory kept in the row

    def __post_init__(self):
        check_types(self, "trial")  # wrong YAML types fail here, naming the field, not inside a trial
        positive = ("lidar_rate_hz", "perception_period_s", "replan_period_s", "control_dt_s", "goal_tolerance_m",
                    "time_limit_s", "planner_time_budget_s", "retry_s", "trajectory_dt_s", "flight_ceiling_m",
                    "fallback_retry_s")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ConfigError(None, f"trial.{name}", f"must be > 0, got {getattr(self, name)!r}")
        if self.stall_recovery_s is not None and not self.stall_recovery_s > 0:
            raise ConfigError(None, "trial.stall_recovery_s", f"must be > 0 or null (off), got {self.stall_recovery_s!r}")
        if self.track_max_lag_m is not None and not self.track_max_lag_m > 0:
            raise ConfigError(None, "trial.track_max_lag_m", f"must be > 0 or null (off), got {self.track_max_lag_m!r}")
        if self.landing_guard_m is not None and not self.landing_guard_m > 0:
            raise ConfigError(None, "trial.landing_guard_m", f"must be > 0 or null (off), got {self.landing_guard_m!r}")
        if not self.stall_progress_m > 0:
            raise ConfigError(None, "trial.stall_progress_m", f"must be > 0, got {self.stall_progress_m!r}")
        if self.stall_recovery_until not in STALL_RECOVERY_UNTIL:
            raise ConfigError(None, "trial.stall_recovery_until",
                              f"must be one of {', '.join(STALL_RECOVERY_UNTIL)}, got {self.stall_recovery_until!r}")
        if self.max_planning_failures < 1:
            raise ConfigError(None, "trial.max_planning_failures", "must be >= 1")
        # these take None for "the preset's"; 0 would silently mean the same through `or`
        for name in ("lidar_h_res", "planner_iterations"):
            v = getattr(self, name)
            if v is not None and v < 1:
                raise ConfigError(None, f"trial.{name}", f"must be >= 1 or null (the default), got {v}")
        if self.lidar_range_m is not None and not self.lidar_range_m > 0:
            raise ConfigError(None, "trial.lidar_range_m", f"must be > 0 or null (the preset's), got {self.lidar_range_m}")
        c = self.prediction_min_confidence
        if c is not None and not 0.0 <= c <= 1.0:
            raise ConfigError(None, "trial.prediction_min_confidence", f"must be in [0, 1] or null, got {c!r}")
        r = self.prediction_risk_min_confidence
        if r is not None and not 0.0 < r < 1.0:
            raise ConfigError(None, "trial.prediction_risk_min_confidence", f"must be in (0, 1) or null (off), got {r!r}")
        if r is not None and not self.prediction_risk_j_per_m > 0:
            raise ConfigError(None, "trial.prediction_risk_j_per_m",
                              f"must be > 0 with prediction_risk_min_confidence set, got {self.prediction_risk_j_per_m!r}")
        m = self.landing_clear_max_p
        if m is not None and not 0.0 < m < 1.0:
            raise ConfigError(None, "trial.landing_clear_max_p", f"must be in (0, 1) or null (off), got {m!r}")
        if self.landing_clear_from not in LANDING_CLEAR_FROM:
            raise ConfigError(None, "trial.landing_clear_from",
                              f"must be one of {', '.join(LANDING_CLEAR_FROM)}, got {self.landing_clear_from!r}")
        if not self.prediction_risk_j_per_m >= 0:
            raise ConfigError(None, "trial.prediction_risk_j_per_m", f"must be >= 0, got {self.prediction_risk_j_per_m!r}")
        n = self.prediction_near_seen_voxels
        if n is not None and not n > 0:
            raise ConfigError(None, "trial.prediction_near_seen_voxels", f"must be > 0 or null (off), got {n!r}")
        per = self.prediction_near_seen_class_voxels
        if per is not None:
            from occrwkv.data.labels import CLASS_ID, DRIVABLE_CLASSES
            for name, v in per.items():
                if name not in CLASS_ID or CLASS_ID[name] == 0 or CLASS_ID[name] in DRIVABLE_CLASSES:
                    raise ConfigError(None, "trial.prediction_near_seen_class_voxels",
                                      f"{name!r} is not an obstacle class (one of car, building, vegetation, ...)")
                if not (v is None or isinstance(v, (int, float)) and v >= 0):
                    raise ConfigError(None, "trial.prediction_near_seen_class_voxels",
                                      f"{name}: must be >= 0 or null (no limit), got {v!r}")
        h = self.prediction_invalidate_within_s
        if h is not None and not h > 0:
            raise ConfigError(None, "trial.prediction_invalidate_within_s", f"must be > 0 or null (off), got {h!r}")
        if not 1 <= self.prediction_persistence <= 255:
            raise ConfigError(None, "trial.prediction_persistence", f"must be in 1..255, got {self.prediction_persistence!r}")
        if self.unknown_policy not in ("optimistic", "pessimistic"):
            raise ConfigError(None, "trial.unknown_policy", "must be optimistic or pessimistic")
        if self.planner is not None:
            from planners.search import PLANNERS  # lazy: only a named planner needs OMPL loaded

            if self.planner not in PLANNERS:
                raise ConfigError(None, "trial.planner",
                                  f"unknown planner {self.planner!r} (one of: {', '.join(PLANNERS)})")

    @classmethod
    def from_dict(cls, data: dict | None, file: str | None = None) -> "TrialConfig":
        """From a YAML mapping (an experiment's `trial:`): unknown fields and wrong types, the
        nested `map:` included, fail naming the file and `trial.field`."""
        return load_dataclass(cls, data, file, "trial")

    @classmethod
    def from_yaml(cls, path: str | Path) -> "TrialConfig":
        data = read_yaml(path) or {}
        if not isinstance(data, dict):
            raise ConfigError(str(path), None, "must be a mapping")
        return cls.from_dict(data.get("trial", data), str(path))

    @property
    def clear_landings_max_p(self) -> float | None:
        """`landing_clear_max_p` as it acts: it refines the observed-landing rule, so without it
        (no guard, or `landing_observed` off) it does nothing."""
        return self.landing_clear_max_p if self.observed_landings else None

    @property
    def observed_landings(self) -> bool:
        """`landing_observed` as it acts: it refines the guard, so with the guard off it does nothing."""
        return self.landing_observed and self.landing_guard_m is not None

    def to_dict(self) -> dict:
        d = asdict(self)
        d["map"]["predicted_exclude_classes"] = list(d["map"]["predicted_exclude_classes"])
        return d

    def lidar_config(self, full_resolution: bool = False):
        """The mapping LiDAR; `full_resolution`: the preset's own azimuth steps (perception)."""
        import occnav.lidar as lidar

        base = getattr(lidar, self.lidar.upper(), None)
        if not isinstance(base, lidar.LidarConfig):
            raise ConfigError(None, "trial.lidar", f"unknown LiDAR preset {self.lidar!r} (VLP16, HDL64)")
        changes = {"num_threads": self.lidar_threads, "range_noise_std_m": self.lidar_noise_std_m}
        if self.lidar_h_res and not full_resolution:
            changes["h_res"] = int(self.lidar_h_res)
        if self.lidar_range_m:
            changes["range_m"] = (base.range_m[0], float(self.lidar_range_m))
        return replace(base, **changes)
