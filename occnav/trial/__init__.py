"""One navigation trial, as stages: `sensing` (LiDAR -> map), `perceiving` (completion ->
fusion), `replanning` (planner map, path, keep-or-replace, fallback), `metrics` (the row), and
`loop` (`simulate`, the loop that runs them); `config` holds `TrialConfig`."""
from occnav.trial.config import TrialConfig
from occnav.trial.loop import TrialResult, run_trial, simulate
from occnav.trial.metrics import MODE_CODE, TRAJ_COLUMNS
from occnav.trial.outputs import write_trial_outputs
from occnav.world.resolve import resolve_world

__all__ = ["TrialConfig", "TrialResult", "simulate", "run_trial", "write_trial_outputs", "resolve_world",
           "MODE_CODE", "TRAJ_COLUMNS"]
