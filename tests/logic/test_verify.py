"""plc-runtime verify's checker: the shipped program passes, three injected defects are each found
with a shortest counterexample, and the abstraction merges only inputs the program cannot tell apart."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from plc_runtime.config.cell import CellConfig
from plc_runtime.image import FloatArray, OutputImage, RobotInputs
from plc_runtime.logic.camera import CameraStage
from plc_runtime.logic.plcopen import EStopDiag
from plc_runtime.logic.program import CellProgram
from plc_runtime.logic.verify.alphabet import T0_S, camera_bands, camera_distances_m, timer_presets_s
from plc_runtime.logic.verify.invariants import INVARIANTS
from plc_runtime.logic.verify.plan import Part, verify
from plc_runtime.logic.verify.report import scenario, trace_lines
from plc_runtime.logic.verify.search import Explorer, replay, search
from plc_runtime.logic.verify.snapshot import Snapshotter
from tests.logic.bench import cell

SCANNER = "scanner:scanner_left"
SMALL_PLAN = [
    Part("scanner", frozenset({SCANNER, "reset"}), 4),
    Part("estop", frozenset({"estop", "reset", "stop_request"}), 3),
    Part("robot", frozenset({"robot_link", "standstill", "stop_request", "robot_tcp"}), 3),
    Part("all", None, 1),
]


class LatchClearsWithoutReset(CellProgram):
    """A fault latch that clears as soon as its cause is gone."""

    def _latch(self, present: dict[str, str], reset_edge: bool) -> tuple[str, ...]:
        return super()._latch(present, True)


class StaleTreatedAsFresh(CellProgram):
    """A scanner frame of any age counts as fresh."""

    def __init__(self, cfg: CellConfig):
        super().__init__(cfg)
        self._max_age_s = math.inf


class SwappedQuadrant(CellProgram):
    """The robot's quadrants mirrored: left read as right."""

    def _robot_quadrants(
        self, robot: RobotInputs, points: FloatArray | None
    ) -> tuple[tuple[int, ...], int, bool]:
        quadrants, reported, target_only = super()._robot_quadrants(robot, points)
        return tuple(1 - q for q in quadrants), 1 - reported, target_only


@pytest.fixture(scope="module")
def cfg() -> CellConfig:
    return cell()


def test_the_shipped_program_passes(cfg: CellConfig) -> None:
    result = verify(cfg, plan=SMALL_PLAN)
    assert result.verdict == "PASS", [
        (c.invariant, c.detail) for r in result.results for c in r.result.counterexamples
    ]
    assert result.states > 100 and result.transitions > result.states
    document = result.as_json()
    assert list(document) == ["verdict", "invariants", "states", "transitions", "depth", "fixpoint"]
    assert [i["name"] for i in document["invariants"]] == list(INVARIANTS)
    assert document["depth"] == 1


def test_a_part_reaches_its_fixpoint(cfg: CellConfig) -> None:
    explorer = Explorer(cfg, vary=frozenset({"estop", "reset"}))
    result = search(explorer, 40)
    assert result.fixpoint and result.verdict == "PASS"
    assert result.depth < 40
    # from a running cell (power-up is healthy): enabled, demand, the wait for Reset, static Reset
    assert result.block_states["estop"] == {
        EStopDiag.ENABLED,
        EStopDiag.DEMAND,
        EStopDiag.WAIT_FOR_RESET_2,
        EStopDiag.STATIC_RESET_2,
    }


@pytest.mark.parametrize(
    ("program", "invariant"),
    [
        (LatchClearsWithoutReset, "fault_latches"),
        (StaleTreatedAsFresh, "never_faster_than_zones"),
        (SwappedQuadrant, "never_faster_than_zones"),
    ],
)
def test_each_injected_defect_is_found(cfg: CellConfig, program: type[CellProgram], invariant: str) -> None:
    result = verify(cfg, factory=program, plan=SMALL_PLAN)
    assert result.verdict == "FAIL"
    assert result.verdicts[invariant] == "FAIL"
    shortest = result.shortest()
    assert shortest is not None
    part, counterexample = shortest
    # the counterexample replays to the same violation at its last scan, and nowhere before
    explorer = Explorer(cfg, program, part.vary)
    rows = replay(explorer, counterexample.steps)
    assert counterexample.invariant in {v.invariant for v in rows[-1][2]}
    assert all(not found for _, _, found in rows[:-1])
    # and the shipped program, fed the same inputs, violates nothing
    assert all(not found for _, _, found in replay(Explorer(cfg, vary=part.vary), counterexample.steps))
    lines = trace_lines(explorer, counterexample)
    assert lines[0].startswith(f"violation: {counterexample.invariant}") and "VIOLATES" in lines[-1]


def test_a_stale_frame_treated_as_fresh_breaks_its_own_invariant_too(cfg: CellConfig) -> None:
    stale = verify(cfg, factory=StaleTreatedAsFresh, plan=SMALL_PLAN[:1])
    assert stale.verdicts["stale_never_speeds_up"] == "FAIL"


def test_the_counterexample_scenario_plays_its_inputs_as_faults(cfg: CellConfig) -> None:
    from plc_runtime.config.faults import FAULT_KINDS

    result = verify(cfg, factory=LatchClearsWithoutReset, plan=SMALL_PLAN)
    shortest = result.shortest()
    assert shortest is not None
    part, counterexample = shortest
    document = scenario(
        Explorer(cfg, LatchClearsWithoutReset, part.vary), counterexample, "../cell.yaml", "x"
    )
    assert document["faults"], document
    assert {f["kind"] for f in document["faults"]} <= set(FAULT_KINDS)
    assert document["duration_s"] > max(f["start_s"] + f["duration_s"] for f in document["faults"])


def test_snapshot_restore_is_the_identity_on_behaviour(cfg: CellConfig) -> None:
    """Restoring a snapshot into another program instance gives the same outputs as going on."""
    explorer = Explorer(cfg)
    other = Explorer(cfg)
    state, _, _ = explorer.initial()
    other.initial()
    a = explorer.alphabet
    rng = np.random.default_rng(3)
    for _ in range(60):
        letter = list(state[1])
        g = int(rng.integers(len(a.groups)))
        letter[g] = int(rng.integers(len(a.groups[g].values)))
        step = (tuple(letter), int(rng.integers(len(a.steps_s))))
        next_state, out, _ = explorer.step(state, step)
        again, out_again, _ = other.step(state, step)
        assert next_state == again
        assert _discrete(out) == _discrete(out_again)
        state = next_state


def test_an_unknown_program_state_is_refused(cfg: CellConfig) -> None:
    program = CellProgram(cfg)
    snap = Snapshotter(program)
    program._new_memory = 1  # type: ignore[attr-defined]
    with pytest.raises(TypeError, match="_new_memory"):
        snap.check_unchanged_layout()


def test_time_steps_pass_every_preset(cfg: CellConfig) -> None:
    explorer = Explorer(cfg)
    presets = timer_presets_s(explorer.program.instances)
    assert cfg.safety.discrepancy_s in presets and cfg.safety.stop_monitoring_s in presets
    steps = explorer.alphabet.steps_s
    assert steps[0] == cfg.scan.period_s
    for preset in presets:
        assert any(preset < step <= preset + 2 * cfg.scan.period_s + 1e-12 for step in steps)


# -- the abstraction merges only what the program cannot tell apart ------------------------------
def _discrete(out: OutputImage) -> tuple[object, ...]:
    return (
        out.stop,
        out.stop_category,
        out.safety_mode,
        out.zones,
        out.mode_cause,
        out.active_faults,
        out.diag,
    )


def test_camera_bands_come_from_the_cells_thresholds() -> None:
    cfg = cell("camera.enabled=true")
    bands = camera_bands(cfg)
    edges = [b.low_m for b in bands[1:]]
    for threshold in (cfg.camera.stop_distance_m, cfg.camera.warning_distance_m):
        assert min(abs(e - threshold) for e in edges) < 1e-6
    # the cap's crossing: V_c k_s(d) = cap
    k = cfg.camera.cap / cfg.speeds.warning_fraction
    cap_m = cfg.camera.stop_distance_m + k * (cfg.camera.warning_distance_m - cfg.camera.stop_distance_m)
    assert min(abs(e - cap_m) for e in edges) < 1e-6


def test_perturbing_a_distance_within_its_band_never_changes_the_discrete_outputs() -> None:
    """Within one band the program's discrete outputs are the same and the fraction moves one way
    with d: the search's representatives stand for the whole band."""
    cfg = cell("camera.enabled=true")
    explorer = Explorer(cfg, vary=frozenset({"camera"}))
    state, _, _ = explorer.initial()
    a = explorer.alphabet
    camera = a.index["camera"]
    stage = CameraStage(cfg)
    rng = np.random.default_rng(7)
    distances = camera_distances_m(a.bands)
    assert len(distances) == 2 * len(a.bands)
    for band in a.bands:
        high = band.high_m if band.high_m != math.inf else band.low_m + 3.0
        samples = np.sort(rng.uniform(band.low_m, high, 12))
        midpoint_value = next(
            v
            for v in a.groups[camera].values
            if a.camera_distance_m(v) == 0.5 * (band.low_m + min(high, band.low_m + 2.0))
        )
        letter = (*state[1][:camera], a.groups[camera].values.index(midpoint_value), *state[1][camera + 1 :])
        _, reference, _ = explorer.step(state, (letter, 0))
        fractions = []
        for d_m in samples:
            skeleton = a.skeleton(midpoint_value, None)
            moved = replace(
                skeleton,
                joints_m=skeleton.joints_m + np.array([d_m - a.camera_distance_m(midpoint_value), 0.0, 0.0]),
            )
            explorer.snap.restore(state[0])
            image = a.image(letter, a.period_s, explorer.snap.last_pulses())
            out = explorer.program.scan(replace(image, skeleton=moved))
            assert _discrete(out) == _discrete(reference), (band, d_m)
            stage._inside = False  # a band's cause is the law's from outside its hysteresis
            assert stage._bound(float(d_m), stage.human_speed_mps).cause == band.cause
            fractions.append(out.safe_fraction)
        assert fractions == sorted(fractions) or fractions == sorted(fractions, reverse=True)
    assert T0_S > 0
