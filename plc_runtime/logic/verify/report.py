"""A counterexample made readable: the trace of its scans (inputs that changed, block states,
outputs, the violation) and the scenario whose fault plan plays its inputs in ``plc-runtime simulate``."""

from __future__ import annotations

from typing import Any

from plc_runtime.logic.verify.search import Counterexample, Explorer, replay

SETTLE_S = 2.0  # simulate's cell comes up (robot client connected, frames flowing) before the first step
# (group kind, abstract value) -> fault plan entries that make the program see it
_SCANNER_FAULTS: dict[str, list[dict[str, Any]]] = {
    "ossd_a_only": [{"kind": "ossd_stuck_low", "channel": "b"}],
    "ossd_b_only": [{"kind": "ossd_stuck_low", "channel": "a"}],
    "protective": [
        {"kind": "ossd_stuck_low", "channel": "a"},
        {"kind": "discrepancy", "channel": "b", "lag_s": 0.0},
    ],
    "pulses_missing": [{"kind": "test_pulse_missing"}],
    "stale": [{"kind": "scanner_frozen"}],
    "field_set_wrong": [{"kind": "field_set_wrong"}],
}
_OTHER_FAULTS: dict[tuple[str, str], list[dict[str, Any]]] = {
    ("camera", "stale"): [{"kind": "camera_dropout"}],
    ("camera", "invalid"): [{"kind": "camera_nan"}],
    ("estop", "both_open"): [{"kind": "estop", "skew_s": 0.0}],
    ("reset", "high"): [{"kind": "reset_edge"}],
    ("robot_link", "heartbeat_frozen"): [{"kind": "robot_link_loss"}],
}


def trace_lines(explorer: Explorer, counterexample: Counterexample) -> list[str]:
    """One line per scan from power-up: time, the inputs that changed, the blocks whose state
    changed, the outputs, and the violation at the last scan."""
    a = explorer.alphabet
    lines = [f"violation: {counterexample.invariant}: {counterexample.detail}"]
    _, _, first = explorer.initial()
    held = a.healthy()
    lines.append(
        f"scan 0 t=0.000 s power-up, healthy inputs: "
        f"fraction {first.safe_fraction:g} {first.safety_mode.name}"
    )
    diag = dict(first.diag)
    t_s = 0.0
    for scan, (step, out, found) in enumerate(replay(explorer, counterexample.steps), start=1):
        letter, dt_index = step
        t_s += a.steps_s[dt_index]
        changed = [
            f"{g.name} {g.values[held[i]]}->{g.values[letter[i]]}"
            for i, g in enumerate(a.groups)
            if letter[i] != held[i]
        ]
        if dt_index:
            changed.append(f"time +{a.steps_s[dt_index]:g} s")
        blocks = [
            f"{name} {diag.get(name, 0):04X}->{code:04X}" for name, code in out.diag if diag.get(name) != code
        ]
        lines.append(
            f"scan {scan} t={t_s:.3f} s inputs: {', '.join(changed) or 'held'}; "
            f"blocks: {', '.join(blocks) or 'unchanged'}; fraction {out.safe_fraction:g}, "
            f"{out.safety_mode.name}{' cat ' + str(out.stop_category) if out.stop else ''}"
            + (f", faults {','.join(out.active_faults)}" if out.active_faults else "")
            + (f"; VIOLATES {', '.join(v.invariant for v in found)}" if found else "")
        )
        held = letter
        diag = dict(out.diag)
    return lines


def scenario(explorer: Explorer, counterexample: Counterexample, cell: str, name: str) -> dict[str, Any]:
    """The scenario (docs/scenarios.md) whose fault plan gives the counterexample's inputs, step by
    step from ``SETTLE_S``; the inputs no fault kind produces are listed under ``not_played`` (a
    key this writer adds for the reader; simulate refuses unknown keys, so it is written as a
    comment by the command line)."""
    a = explorer.alphabet
    times = [SETTLE_S]
    for _, dt_index in counterexample.steps:
        times.append(times[-1] + a.steps_s[dt_index])
    letters = [a.healthy()] + [letter for letter, _ in counterexample.steps]
    faults: list[dict[str, Any]] = []
    not_played: list[str] = []
    for g, group in enumerate(a.groups):
        run_value: str | None = group.values[letters[0][g]]
        run_start = 0
        for i in range(1, len(letters) + 1):
            value = group.values[letters[i][g]] if i < len(letters) else None
            if value == run_value:
                continue
            if run_value is not None and run_value != group.values[a.healthy()[g]]:
                start_s, end_s = times[run_start], times[i] if i < len(times) else times[-1] + a.period_s
                entries = _entries(group.name, run_value)
                if entries is None:
                    not_played.append(f"{group.name} {run_value} from {start_s:.3f} s to {end_s:.3f} s")
                for entry in entries or []:
                    # a device shows some faults only after a while: start them that much earlier
                    begin_s = max(0.0, start_s - _lead_s(explorer, group.name, entry["kind"]))
                    faults.append(
                        {
                            **entry,
                            "start_s": round(begin_s, 6),
                            "duration_s": round(max(end_s - begin_s, a.period_s), 6),
                        }
                    )
            run_value, run_start = value, i
    faults.sort(key=lambda f: (f["start_s"], f["kind"]))
    return {
        "name": name,
        "cell": cell,
        "duration_s": round(times[-1] + 1.0, 6),
        "seed": 0,
        "faults": faults,
        "not_played": not_played,
    }


def _lead_s(explorer: Explorer, group: str, kind: str) -> float:
    """How long before the program sees it a fault must start: a frozen scanner's last frame must
    be older than ``safety.max_frame_age_s``, a camera without frames older than its max age."""
    cfg = explorer.cfg
    if kind == "scanner_frozen":
        name = group.split(":", 1)[1]
        frame_s = next(s.frame_period_s for s in cfg.scanners if s.name == name)
        return cfg.safety.max_frame_age_s + frame_s + cfg.scan.period_s
    if kind == "camera_dropout":
        return cfg.camera.max_frame_age_s + 1.0 / cfg.camera.rate_hz + cfg.scan.period_s
    return 0.0


def _entries(group: str, value: str) -> list[dict[str, Any]] | None:
    """The fault plan entries for one abstract value held over a run of scans ([] = healthy)."""
    if group.startswith("scanner:"):
        if value in ("free",):
            return []
        entries = _SCANNER_FAULTS.get(value)
        return None if entries is None else [{**e, "device": group.split(":", 1)[1]} for e in entries]
    if value in ("nobody", "closed", "low", "heartbeat_changing"):
        return []
    return _OTHER_FAULTS.get((group, value))
