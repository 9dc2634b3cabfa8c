"""What `occnav trial` writes: metrics.json, trajectory.csv (every control step), trajectory.png."""
from __future__ import annotations

import json
from pathlib import Path

from occnav.trial.metrics import MODE_CODE, TRAJ_COLUMNS


def write_trial_outputs(result, out: str | Path) -> None:
    from occnav.report import plot_trial

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    row = {k: v for k, v in result.row.items() if k != "trajectory"}
    (out / "metrics.json").write_text(json.dumps(row, indent=2) + "\n", encoding="utf-8")
    names = {v: k for k, v in MODE_CODE.items()}
    with open(out / "trajectory.csv", "w", encoding="utf-8") as fh:
        fh.write(",".join(TRAJ_COLUMNS) + "\n")
        for r in result.trajectory:
            fh.write(f"{r[0]:.3f},{r[1]:.4f},{r[2]:.4f},{r[3]:.4f},{r[4]:.4f},{names.get(int(r[5]), 'drive')}\n")
    plot_trial(result, out / "trajectory.png")
