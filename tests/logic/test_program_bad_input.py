"""Bad input never crashes the program and never raises the fraction: any numbers at all (NaN,
infinities, negative times, odd integers, malformed arrays) in any field of the image."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from plc_runtime.image import (
    FAULT_BITS,
    EStopFrame,
    InputImage,
    OperatorCommands,
    OssdPair,
    OutputImage,
    RobotGeometry,
    RobotInputs,
    SafetyMode,
    ScannerFrame,
    SkeletonFrame,
    Zone,
    forced_safe,
)
from plc_runtime.logic.program import CellProgram
from tests.logic.bench import cell

any_float = st.floats(allow_nan=True, allow_infinity=True)
odd_coordinates = st.sampled_from([0.0, 0.4, -1.5, 3.0, math.nan, math.inf, -math.inf, 1e300, -1e-300])
any_int = st.integers(min_value=-(2**40), max_value=2**40)
pairs = st.lists(st.builds(OssdPair, st.booleans(), st.booleans(), any_int, any_int), max_size=3)
frames = st.builds(
    ScannerFrame,
    name=st.just("s"),
    frame=any_int,
    capture_t_s=any_float,
    ossd=pairs.map(tuple),
    warning_free=st.lists(st.booleans(), max_size=3).map(tuple),
    field_set=any_int,
)
joint_arrays = st.one_of(
    arrays(np.float64, (32, 3), elements=odd_coordinates),
    arrays(np.float64, st.sampled_from([(31, 3), (32, 2), (0, 3)]), elements=odd_coordinates),
)
skeletons = st.one_of(
    st.none(),
    st.builds(
        SkeletonFrame,
        frame=any_int,
        capture_t_s=any_float,
        joints_m=joint_arrays,
        valid=arrays(np.bool_, st.sampled_from([(32,), (5,)])),
        other_bodies=st.lists(
            st.one_of(st.tuples(joint_arrays, arrays(np.bool_, (32,))), st.just("junk")), max_size=2
        ).map(tuple),
    ),
)
geometries = st.one_of(
    st.none(),
    st.builds(
        RobotGeometry,
        points_m=arrays(np.float64, st.sampled_from([(3, 3), (2, 3)]), elements=odd_coordinates),
    ),
)
robots = st.builds(
    RobotInputs,
    connected=st.booleans(),
    heartbeat_age_s=any_float,
    target_quadrant=any_int,
    status_bits=any_int,
    lyapunov_v=any_float,
    geometry=geometries,
)
images = st.builds(
    InputImage,
    scan=st.integers(min_value=0, max_value=10**6),
    t_s=any_float,
    dt_s=any_float,
    scanners=st.lists(frames, max_size=3).map(tuple),
    skeleton=skeletons,
    estop=st.builds(EStopFrame, st.booleans(), st.booleans(), st.booleans()),
    robot=robots,
    commands=st.builds(OperatorCommands, st.booleans(), st.booleans()),
    watchdog_tripped=st.booleans(),
)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(images, min_size=1, max_size=8), st.sampled_from(["proposed", "traditional", "autonomous"]))
def test_any_image_gives_a_well_formed_output_and_a_bad_scanner_frame_stops(
    sequence: list[InputImage], mode: str
) -> None:
    cfg = cell("camera.enabled=true", "camera.measured_human_speed=true", f"cell.mode={mode}")
    program = CellProgram(cfg)
    for image in sequence:
        out = program.scan(image)
        assert 0.0 <= out.safe_fraction <= 1.0
        assert out.stop is (out.safe_fraction == 0.0)
        assert out.zones[0] in Zone and out.zones[1] in Zone
        assert len(out.diag) == 8 and out.field_sets == (0, 0)
        assert not math.isnan(out.k_s)
        ages = [image.t_s - frame.capture_t_s for frame in image.scanners[:2]]  # the cell has two
        if len(image.scanners) < 2 or not all(-0.002 <= age <= cfg.safety.max_frame_age_s for age in ages):
            assert out.safe_fraction == 0.0 and "scanner_stale" in out.active_faults


def test_forced_safe_names_a_stalled_scan_and_a_watchdog_apart() -> None:
    base = OutputImage(
        scan=1,
        t_s=0.0,
        safe_fraction=1.0,
        stop=False,
        stop_category=-1,
        safety_mode=SafetyMode.NORMAL,
        zones=(Zone.NORMAL, Zone.NORMAL),
        robot_quadrant=0,
    )
    stalled = forced_safe(base, 2, 0.1, "scan_stalled")
    assert stalled.active_faults == ("scan_stalled",) and stalled.fault_bits == FAULT_BITS["scan_stalled"]
    assert stalled.safe_fraction == 0.0 and stalled.stop and not stalled.robot_enable
    watchdog = forced_safe(base, 2, 0.1, "watchdog_time")
    assert watchdog.active_faults == ("watchdog",)
    assert dict(watchdog.fault_causes) == {"watchdog": "watchdog_time"}
    again = forced_safe(watchdog, 3, 0.2, "watchdog_overruns")
    assert again.fault_causes == watchdog.fault_causes  # the first cause stays
