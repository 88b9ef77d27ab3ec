"""``plc-runtime kpi SCENARIO``: the mode matrix pfl, traditional, quadrants, proposed, autonomous.

Runs the scenario's workflow in every mode, R runs each (seeds S, S+1, ...: paired across modes),
on every core or a Dask cluster (``--scheduler``), and writes kpi.csv, paired.csv, kpi.md, the
figures and report.html to DIR; ``--sweep KEY=V1,V2`` (one or two keys) reruns the comparison for
every value and plots each KPI against it; ``--sensitivity`` the one-at-a-time tornado (at
``--sensitivity-runs`` / ``--sensitivity-units``, by default the study's own size).
docs/kpi.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from plc_runtime.app.commands.common import EXIT_INVALID, EXIT_OK, add_set_argument

DEFAULT_UNITS = 10  # --units without a shift


def register(commands: Any) -> None:
    parser: argparse.ArgumentParser = commands.add_parser(
        "kpi",
        help="run a workflow scenario in the five modes; write the KPI tables, figures and report.html",
    )
    parser.add_argument(
        "scenario", help="scenario with a workflow, e.g. configs/scenarios/stent_gun_kpi.yaml"
    )
    parser.add_argument(
        "--units",
        type=int,
        help="units per run (default 10; none with a scenario that sets workflow.shift_s: its runs make "
        "units until the shift ends)",
    )
    parser.add_argument(
        "--warmup-units",
        type=int,
        default=1,
        help="the first N units of each run are run and plotted but left out of the KPIs (default 1)",
    )
    parser.add_argument(
        "--runs", type=int, default=1, help="runs per mode, each with its own seed (default 1)"
    )
    parser.add_argument(
        "--seed", type=int, help="seed of run 0; run r uses seed + r (default: the scenario's)"
    )
    parser.add_argument("--out", help="output folder (default: out/kpi/NAME/ of the scenario)")
    parser.add_argument(
        "--cell", help="run on this cell file instead of the scenario's (a layout failing check is named)"
    )
    add_set_argument(parser, "override a scenario key, or a cell key as cell.KEY; repeatable")
    parser.add_argument(
        "--sweep",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="rerun the comparison for each value (one or two keys: every combination)",
    )
    parser.add_argument(
        "--modes",
        default="pfl,traditional,quadrants,proposed,autonomous",
        help="modes to run, comma-separated (default all five)",
    )
    parser.add_argument("--jobs", type=int, default=0, help="worker processes (default 0: one per core)")
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default="",
        help="run on a Dask distributed scheduler (tcp://host:8786), or local:N for a LocalCluster of "
        "N workers (the 'cluster' extra); default: the local process pool",
    )
    parser.add_argument(
        "--reaction",
        metavar="FILE",
        help="the controller reaction time measured over real sockets (benchmarks/robot_reaction.py writes "
        "out/bench_reaction.json), shown beside the simulated one",
    )
    parser.add_argument(
        "--sensitivity",
        action="store_true",
        help="also the one-at-a-time sensitivity (+-20 %%) of CT(proposed) - CT(pfl): sensitivity.csv, "
        "tornado.png",
    )
    parser.add_argument(
        "--sensitivity-runs",
        type=int,
        metavar="N",
        help="runs per mode and setting of the sensitivity (default: --runs); the report says what it ran at",
    )
    parser.add_argument(
        "--sensitivity-units",
        type=int,
        metavar="N",
        help="units per run of the sensitivity (default: --units)",
    )
    parser.add_argument(
        "--traces", action="store_true", help="also write every run's trace.csv (one row per scan)"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    parser.set_defaults(handler=run)


def _arguments(args: argparse.Namespace) -> list[str]:
    """The problems with the numbers and lists of the command line (ConfigError lines)."""
    from plc_runtime.config.schema import ConfigError
    from plc_runtime.study.study import MODES

    problems = []
    numbers = (
        ("--units", args.units, 1),
        ("--runs", args.runs, 1),
        ("--jobs", args.jobs, 0),
        ("--warmup-units", args.warmup_units, 0),
        ("--sensitivity-runs", args.sensitivity_runs, 1),
        ("--sensitivity-units", args.sensitivity_units, 1),
    )
    for name, value, low in numbers:
        if value is not None and value < low:
            problems.append(f"{name}: must be >= {low}, got {value}")
    modes = [m.strip() for m in args.modes.split(",")]
    for mode in modes:
        if mode not in MODES:
            problems.append(f"--modes: {mode!r} is not one of {', '.join(MODES)}")
    if len(set(modes)) != len(modes):
        problems.append(f"--modes: each mode once, got {args.modes}")
    if args.scheduler:
        from plc_runtime.study.cluster import local_workers

        try:
            local_workers(args.scheduler)
        except ConfigError as exc:
            problems += exc.problems
    if not args.sensitivity:
        for name in ("--sensitivity-runs", "--sensitivity-units"):
            if getattr(args, name[2:].replace("-", "_")) is not None:
                problems.append(f"{name}: only with --sensitivity")
    if len(args.sweep) > 2:
        problems.append(f"--sweep: one or two keys, got {len(args.sweep)}")
    return problems


def study_units(units: int | None, scenario: Any) -> int | None:
    """--units as given; else 10, or None when the scenario sets a shift (units until it ends;
    an explicit --units with a shift is refused by the study's plan)."""
    if units is not None:
        return units
    workflow = scenario.workflow
    return None if workflow is not None and workflow.shift_s is not None else DEFAULT_UNITS


def run(args: argparse.Namespace) -> int:
    from plc_runtime.config.scenario import load_scenario, split_cell_overrides
    from plc_runtime.config.schema import ConfigError

    try:
        import matplotlib  # noqa: F401  (the figures and the report need the report extra)
    except ImportError:
        print(
            "plc-runtime kpi: the figures need matplotlib, which the 'report' extra installs: "
            "pip install 'plc_runtime[report]'",
            file=sys.stderr,
        )
        return EXIT_INVALID
    from plc_runtime.study.publish import command_line, publish
    from plc_runtime.study.study import Study, parse_sweep, run_study
    from plc_runtime.study.summary import load_measured

    problems = _arguments(args)
    if problems:
        raise ConfigError(problems)
    sweep = tuple((key, tuple(values)) for key, values in map(parse_sweep, args.sweep))
    keys = [key for key, _ in sweep]
    if len(set(keys)) != len(keys):
        raise ConfigError([f"--sweep: each key once, got {', '.join(keys)}"])
    scenario = load_scenario(args.scenario, split_cell_overrides(args.overrides)[0])
    units = study_units(args.units, scenario)
    out = args.out or str(Path("out") / "kpi" / scenario.name)
    study = Study(
        scenario=args.scenario,
        overrides=tuple(args.overrides),
        modes=tuple(m.strip() for m in args.modes.split(",")),
        units=units,
        runs=args.runs,
        seed=args.seed,
        out=out,
        sweep=sweep,
        jobs=args.jobs,
        traces=args.traces,
        warmup_units=args.warmup_units,
        scheduler=args.scheduler,
        cell=args.cell,
    )
    cell_name = Path(args.cell).name if args.cell else scenario.cell_path.name
    measured = load_measured(args.reaction, cell_name) if args.reaction else None
    result = run_study(study, sys.stderr, show_progress=not args.no_progress)
    sensitivity = None
    if args.sensitivity:
        sensitivity = _sensitivity(study, result, args, not args.no_progress)
    typed = getattr(args, "argv", [])
    after = typed[typed.index("kpi") + 1 :] if "kpi" in typed else [args.scenario]
    written = publish(result, command_line(after), measured, sensitivity)
    for point in result.points:
        label = (" at " + ", ".join(study.point_items(point.point))) if point.point else ""
        for m in point.modes:
            made = f"units {m.units_done_mean:g}" + (f"/{m.units}" if m.units else " in the shift")
            print(
                f"{m.mode:<12}{label}: CT {m.ct_mean_s:.1f} s (+- {m.ct_std_s:.1f}), OEE {m.oee.oee:.6g}, "
                f"FR {m.fr:.6g}, RT controller {m.rt_controller_ms:.2f} ms, stops {m.stops:.1f} per run, "
                + made
            )
    print(
        f"{len([r for p in result.points for runs in p.runs.values() for r in runs])} runs, "
        f"{result.simulated_s:.0f} s simulated in {result.wall_s:.1f} s"
    )
    if sensitivity is not None:
        for row in sensitivity.rows:
            print(
                f"sensitivity {row.label}: CT(proposed) - CT(pfl) {row.low_diff_s:.1f} s at -20 %, "
                f"{row.high_diff_s:.1f} s at +20 % (base {sensitivity.base_s:.1f} s)"
            )
        print(sensitivity.size_line())
    print("wrote " + ", ".join(str(path) for path in written))
    return EXIT_OK


def _sensitivity(study: Any, result: Any, args: argparse.Namespace, show_progress: bool) -> Any:
    """The one-at-a-time study around the first point (``sensitivity.Sensitivity``), at
    --sensitivity-runs and --sensitivity-units (default: the study's)."""
    from plc_runtime.study.sensitivity import run_sensitivity

    point = result.points[0]
    cfg = next(iter(point.cells.values()))
    return run_sensitivity(
        study, point.scenario, cfg, sys.stderr, show_progress, args.sensitivity_runs, args.sensitivity_units
    )
