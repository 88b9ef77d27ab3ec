"""What ``plc-runtime check`` prints about a valid cell config.
"""

from __future__ import annotations

from plc_runtime.config.cell import QUADRANTS, AreaConfig, CellConfig, ScannerConfig
from plc_runtime.config.fields import scanner_field_sets


def summary_lines(cfg: CellConfig) -> list[str]:
    """What ``plc-runtime check`` prints about a valid config."""
    area = cfg.area
    version = ".".join(str(v) for v in cfg.rtde.controller_version)
    lines = [
        f"cell {cfg.cell.name!r} ({cfg.source}), mode {cfg.cell.mode}",
        f"scan period {cfg.scan.period_s * 1e3:g} ms, watchdog {cfg.scan.watchdog_s * 1e3:g} ms "
        f"x{cfg.scan.watchdog_sensitivity}",
        f"robot {cfg.robot.model}, reach {cfg.robot.reach_m:g} m + tool {cfg.robot.tool_length_m:g} m, "
        f"reaction {cfg.robot.reaction_time_s * 1e3:g} ms, stopping {cfg.robot.stopping_time_s * 1e3:g} ms, "
        f"working quadrant {cfg.robot.working_quadrant}",
        f"rtde {cfg.rtde.host}:{cfg.rtde.port}, controller {version}, {cfg.rtde.base_rate_hz:g} Hz",
        f"speeds full {cfg.speeds.full_tcp_mps:g} m/s; fractions normal {cfg.speeds.normal_fraction:g}, "
        f"warning {cfg.speeds.warning_fraction:g}, danger {cfg.speeds.danger_fraction:g}",
        f"area x {area.near_x_m:g}..{area.near_x_m + area.length_m:g} m, width {area.width_m:g} m, "
        f"split at y = {area.centre_y_m:g} m",
        "quadrants:",
    ]
    for quadrant in QUADRANTS:
        guards = [s for s in cfg.scanners if s.quadrant == quadrant]
        lines.append(f"  {quadrant}: " + ", ".join(s.name for s in guards))
    lines.append("fields:")
    for s in cfg.scanners:
        lines.append(
            f"  {s.name}: {_fields_summary(s, area)}, plane {s.height_m:g} m, "
            f"response {s.response_time_s * 1e3:g} ms"
        )
    return lines


def _fields_summary(scanner: ScannerConfig, area: AreaConfig) -> str:
    if scanner.protective_field is not None and scanner.warning_field is not None:
        return (
            f"protective {area.near_x_m:g}..{area.near_x_m + scanner.protective_field.depth_m:g} m, "
            f"warning ..{area.near_x_m + scanner.warning_field.depth_m:g} m"
        )
    sets = scanner_field_sets(scanner, area)
    described = (
        f"{i}: {len(fs.protective_fields)} protective, {len(fs.warning_fields)} warning"
        for i, fs in enumerate(sets)
    )
    return f"{len(sets)} field sets (" + "; ".join(described) + ")"
