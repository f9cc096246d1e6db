"""Report figures and markdown for closed-loop trials (matplotlib, Agg backend)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rsc_description import PAD_NAMES
from rsc_experiments.metrics import TrialTrace

MODE_COLORS = {"internal_force": "tab:blue", "uniform": "tab:orange", "off": "tab:gray", "prototype": "tab:red"}

#: The paper's figures (Ayral et al.), for the side-by-side table.
PAPER = {
    "onset_delay_ms": "20.4 ± 6",
    "offset_delay_ms": "127.2 ± 130",
    "reaction_to_stop_ms": "185 ± 27",
    "displacement_during_reaction_mm": "2.8 ± 1.5",
    "reaction_latency_ms": "100-400 (prototype), ~30 (theory)",
    "sym2_intermediate_20N.travel_mm": "20",
    "distal2_2to6N.travel_mm": "3",
    "tri_asym_10N.travel_mm": "19",
}


def plot_trial_comparison(runs: dict[str, tuple[TrialTrace, dict[str, np.ndarray]]], title: str, out: Path) -> Path:
    """One figure, one column per mode: traction, normal forces, displacement, slip, alpha."""
    modes = list(runs)
    fig, axes = plt.subplots(5, len(modes), figsize=(4.2 * len(modes), 11), sharex="col", squeeze=False)
    for j, mode in enumerate(modes):
        tr, s = runs[mode]
        t0 = 0.0  # simulation time: the same trial time axis for every configuration
        ax = axes[:, j]
        ax[0].plot(tr.t - t0, tr.traction, color="k")
        ax[0].set_title(mode)
        active = [i for i in range(tr.normal_forces.shape[1]) if np.max(tr.normal_forces[:, i]) > 0.05]
        for i in active:
            ax[1].plot(tr.t - t0, tr.normal_forces[:, i], label=PAD_NAMES[i])
        if active:
            ax[1].legend(fontsize=6, loc="upper left")
        ax[2].plot(tr.t - t0, tr.displacement * 1e3, color=MODE_COLORS.get(mode, "tab:blue"))
        ax[2].fill_between(tr.t - t0, 0, 1, where=tr.slipping, transform=ax[2].get_xaxis_transform(),
                           color="tab:red", alpha=0.12, label="truth slip")
        ax[2].legend(fontsize=6, loc="upper left")
        if s.get("slip_t") is not None and len(s["slip_t"]):
            ax[3].plot(s["slip_t"] - t0, s["slip_prob"], color="tab:purple", lw=0.8, label="max p(slip)")
            ax[3].step(s["slip_t"] - t0, s["slip_flag"].astype(float), where="post", color="tab:red", lw=1.2, label="slip flag")
            ax[3].legend(fontsize=6, loc="upper left")
        if s.get("alpha_t") is not None and len(s["alpha_t"]):
            ax[4].plot(s["alpha_t"] - t0, s["alpha"], color="tab:green")
        if tr.react_applied_t is not None:
            for a in ax:
                a.axvline(tr.react_applied_t - t0, color="tab:green", ls="--", lw=0.8)
        ax[4].set_xlabel("time [s]")
    for i, label in enumerate(["traction [N]", "normal force [N]", "displacement [mm]", "slip", "alpha [N]"]):
        axes[i, 0].set_ylabel(label)
    fig.suptitle(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def fmt(x: Any, digits: int = 2) -> str:
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    if isinstance(x, str) and not x:
        return "-"
    if isinstance(x, float):
        return f"{x:.{digits}f}"
    return str(x)


def markdown_table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def summary_of(values: list[float]) -> dict[str, float]:
    from rsc_experiments.metrics import summarize

    return summarize(values)


ROWS = (
    ("travel before arrest [mm]", "travel_mm", 2),
    ("arrested", "arrested", 0),
    ("failure (not_stopped / alpha_at_limit_without_slip / over_squeeze)", "failure_reason", 0),
    ("time to arrest [ms]", "time_to_arrest_ms", 0),
    ("slip events after the first (re-slips once held)", "reslip_events", 0),
    ("travel after the arrest, to the trial's end [mm]", "travel_after_arrest_mm", 3),
    ("slip onset -> reacting command applied [ms]", "reaction_latency_ms", 1),
    ("displacement during reaction [mm]", "displacement_during_reaction_mm", 2),
    ("induced off-axis motion [mm]", "induced_off_axis_mm", 3),
    ("induced rotation [deg]", "induced_rotation_deg", 3),
    ("induced net contact force off the pull axis [N]", "induced_net_force_N", 2),
    ("peak total normal force after the release [N]", "peak_normal_force_N", 1),
    ("nominal grip (total normal force under tau_base) [N]", "nominal_grip_N", 1),
    ("over-squeeze (peak / nominal)", "over_squeeze", 2),
    ("alpha at its limit without slip", "alpha_at_limit_without_slip", 0),
    ("peak single-pad normal force [N]", "peak_pad_normal_force_N", 1),
    ("onset detection delay [ms]", "onset_delay_ms", 1),
    ("offset detection delay [ms]", "offset_delay_ms", 1),
    ("false alarms", "false_alarms", 0),
    ("slip flag on without slip [fraction of the no-slip time]", "flag_on_no_slip_fraction", 2),
    ("slip flag stuck on from the start", "stuck_from_start", 0),
    ("max torque-limit violation [N m]", "max_torque_violation_Nm", 3),
)


def realtime_lines(summary: dict[str, Any]) -> list[str]:
    """The wall-clock figures of the realtime run, if there was one."""
    t = summary["modes"].get("realtime", {}).get("timing")
    if not t:
        return []
    s2c = t.get("sensor_to_command_wall_ms") or {}
    missing = {k: v["missing"] for k, v in (t.get("delivery") or {}).items()}

    def first(x: Any) -> Any:
        return x[0] if isinstance(x, list) and x else (x.get("median") if isinstance(x, dict) else x)

    return [
        f"Realtime run (wall clock, x{fmt(t.get('real_time_factor_requested'), 2)} requested, "
        f"x{fmt(first(t.get('real_time_factor_achieved')), 2)} achieved; bench held "
        f"{fmt(first(t.get('bench_held_ms')), 0)} ms until the graph was live; schedule slipped "
        f"{fmt(first(t.get('schedule_slipped_ms')), 0)} ms): PzE chunk -> torque command at the probe, wall clock, "
        f"p50 {fmt(s2c.get('p50'), 1)} / p95 {fmt(s2c.get('p95'), 1)} / p99 {fmt(s2c.get('p99'), 1)} / "
        f"max {fmt(s2c.get('max'), 1)} ms; messages missing at the probe {missing}; controller watchdog after "
        f"the fixture release {fmt(first(t.get('watchdog_s_after_release')), 3)} s.",
        "",
    ]


def demo_markdown(summary: dict[str, Any], figure: str) -> str:
    modes = list(summary["modes"])
    lines = [
        f"# RSC closed-loop demo: {summary['scenario']} (seed {summary['seed']})",
        "",
        "The whole graph ran as separate processes (one per node, started as `ros2 run` would)",
        "against the lockstep simulator; the same trial was run with the internal-force",
        "controller, the uniform (parallel-jaw) baseline and no reaction, and once more with the",
        "internal-force controller against the simulator on the wall clock (`realtime` column:",
        "the simulator does not wait for the graph, as a hand would not). Times are sensor /",
        "simulation time; definitions in the README (\"Measured numbers\").",
        "",
        markdown_table(["", *modes], [[label, *[summary["modes"][m].get(key) for m in modes]] for label, key, _ in ROWS]),
        "",
        f"![trial]({figure})",
        "",
        "Per-hop wall time through the graph (probe receive times, median ms):",
        "",
        markdown_table(
            ["hop", *modes],
            [[hop, *[summary["modes"][m]["hop_wall_ms"].get(hop, {}).get("median") for m in modes]]
             for hop in ("pze_stream", "slip_detector", "controller")],
        ),
        "",
        *realtime_lines(summary),
        "Bags (rosbag2 layout, MCAP) of each run are in `bags/`; replay one with",
        "`./rsc replay bags/<mode>`.",
        "",
    ]
    return "\n".join(lines)
