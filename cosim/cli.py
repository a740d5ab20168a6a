"""The ``cosim`` command line.

Commands:
  cosim plan CASE [--planner NAME ...] [--json] [--out DIR] [--ttc-model MODEL]
      planner-only study on the paper's cases (lane-change-jerk, consecutive, overtaking, half-lane, ablation,
      intersection-avoidance)
  cosim run SCENARIO [--planner NAME] [--density VEH_H_LANE] [--seed N] [--duration S] [--style NAME]
            [--out DIR] [--gui] [--json]
      one closed-loop SUMO run (SCENARIO: ramp, highway, intersection or a scenario .toml file)
  cosim measures RUN_DIR [--json]
      recompute a run's summary from its stored per-step logs and compare it with its summary.json
  cosim animate RUN_DIR -o FILE.gif|FILE.mp4 [--fps N] [--every N] [--window-m M] [--start-s S] [--end-s S]
      top-down animation of a stored run (lanes, vehicles, the ego's paths, a TTC/gap strip)
  cosim scenario new --net NET.net.xml|CONFIG.sumocfg [--from EDGE --to EDGE] -o SCENARIO.toml [--force]
  cosim scenario check SCENARIO.toml
      write a commented starting scenario for a network; validate a scenario and say what a run will do
  cosim sweep EXPERIMENT [--workers N] [--seeds A:B] [--scheduler ADDRESS] [-o DIR] [--retries N]
              [--timeout-s S] [--sumo-arg OPTION=VALUE] [--fcd] [--resummarise]
      a grid of runs (scenario x density x planner x config x seed) from an experiment file; resumable
  cosim report RESULTS_DIR [-o report.html] [--baseline PLANNER] [--measures M ...]
      statistical safety report from a results folder (summary.parquet or summary.csv)

Every user error prints one line ``cosim: error: ...`` and exits with code 2; ``--debug`` (anywhere) shows the
traceback instead; ``--version`` (anywhere) names cosim and its SUMO. ``-o``/``--out`` is where every command
writes.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
from pathlib import Path
from typing import Any, Callable, Sequence

from cosim.errors import CosimError, InputError
from cosim.jsonio import json_text

TABLE_COLUMNS = ("planner", "max_lat_jerk_m_s3", "rms_lat_jerk_m_s3", "max_lat_acc_m_s2", "max_curvature_1_m",
                 "min_ttc_s", "ttc_violations", "min_distance_m", "duration_s", "solve_ms", "iterations")


class ArgumentParser(argparse.ArgumentParser):
    """argparse that raises InputError instead of printing usage and exiting."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise InputError(f"{message} (see '{self.prog} --help')")


def _format(value: Any) -> str:
    if isinstance(value, float):
        return "inf" if math.isinf(value) else f"{value:.4g}"
    return str(value)


def _format_list(values: Sequence[float]) -> str:
    return "[" + ", ".join(_format(float(v)) for v in values) + "]"


def print_table(rows: list[dict[str, Any]], columns: Sequence[str]) -> None:
    cells = [[_format(row.get(c, "")) for c in columns] for row in rows]
    widths = [max(len(c), *(len(r[i]) for r in cells)) for i, c in enumerate(columns)]
    print("  ".join(c.rjust(w) for c, w in zip(columns, widths)))
    for r in cells:
        print("  ".join(v.rjust(w) for v, w in zip(r, widths)))


def command_plan(args: argparse.Namespace) -> int:
    from cosim.planning.cases import study_cases
    from cosim.planning.registry import PLANNERS
    from cosim.planning.study import measure, write_figures

    if args.case == "intersection-avoidance":  # a level study, not a planner comparison (cosim.planning.intersection)
        from cosim.planning import intersection
        return intersection.command(args.planner, args.json, Path(args.out) if args.out else None)
    planners = args.planner or list(PLANNERS)
    for name in planners:
        if name not in PLANNERS:
            raise InputError(f"unknown planner {name!r} (expected one of: {', '.join(PLANNERS)})",
                             field="--planner")
    cases = study_cases(args.case)
    rows: list[dict[str, Any]] = []
    out = Path(args.out) if args.out else None
    for case in cases:
        if args.ttc_model:
            case = dataclasses.replace(case, parameters=case.parameters.replace(ttc_model=args.ttc_model))
        results = {}
        for name in planners:
            row, result = measure(case, name)
            rows.append(row)
            results[name] = result
        if out is not None:
            write_figures(case, results, out)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "plan.json").write_text(json_text(rows))
    if args.json:
        print(json_text(rows), end="")
    else:
        columns = (("case", "config") if args.case in ("ablation", "lane-change-jerk") else ()) + TABLE_COLUMNS
        print_table(rows, columns)
        for row in rows:
            if row["planner"] == "ttc-double-quintic":
                terms = ", ".join(f"{name} {_format(value)}" for name, value in row["cost_terms"].items())
                print(f"ttc-double-quintic on {row['case']}/{row['config']}: status {row['status']}"
                      f"{'' if row['feasible'] else ' (NO collision-free plan)'}, delays {row['delays_s']} s, "
                      f"durations {row['durations_s']} s, target speeds {_format_list(row['target_speeds_m_s'])} m/s, "
                      f"junction ratios {row['junction_ratios']}; cost {terms}")
        if out is not None:
            print(f"figures and plan.json written to {out}/")
    return 0


RUN_SUMMARY_SHOWN = ("status", "mission_success", "mission_time_s", "collisions", "min_ttc_s", "min_gap_m",
                     "tet_3s_s", "max_lat_jerk_m_s3", "rms_lat_jerk_m_s3", "throughput_veh_h", "inserted",
                     "demanded", "planner_fallbacks", "wall_s", "sim_s")


def command_run(args: argparse.Namespace) -> int:
    from cosim.experiment.runner import RunSpec, run
    from cosim.experiment.scenario import load_scenario

    spec = RunSpec(args.scenario, planner=args.planner, density_veh_h_lane=args.density, seed=args.seed,
                   duration_s=args.duration, gui=args.gui, ssm=args.ssm, no_ego_baseline=args.no_ego_baseline,
                   fcd=args.fcd, sumo_args=tuple(args.sumo_arg or ()), style=args.style or "",
                   gui_screenshots_s=tuple(args.gui_screenshot or ()))
    if args.gui and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise InputError("sumo-gui needs a display, but DISPLAY is not set (run under X11/Wayland or xvfb-run)",
                         field="--gui")
    out = Path(args.out) if args.out else Path("results") / "runs" / (
        f"{Path(args.scenario).stem}-{args.planner}-seed{args.seed}")
    scenario = load_scenario(args.scenario)  # bad input fails here, before anything is printed or SUMO starts
    if args.style:
        from dataclasses import replace
        try:
            replace(scenario.settings.controller, style=args.style)
        except InputError as error:  # an unknown style (the scenario may define its own)
            raise InputError(error.message, field="--style") from None
    result = run(spec, out, progress=True)  # says what runs where once the input is checked
    summary = result.summary
    if args.json:
        print(json_text(summary), end="")
    else:
        width = max(map(len, RUN_SUMMARY_SHOWN))
        for name in RUN_SUMMARY_SHOWN:
            print(f"{name.rjust(width)}  {_format(summary.get(name, ''))}")
        print(f"per-step logs and the full summary written to {out}/")
    if summary["status"] != "ok":
        print(f"cosim: run failed: {summary['error']}", file=sys.stderr)
        return 1
    return 0


def command_measures(args: argparse.Namespace) -> int:
    from cosim.experiment.run_summary import recompute

    summary, differences = recompute(args.run_dir)
    if args.json:
        print(json_text(summary), end="")
    else:
        width = max(map(len, summary))
        for name, value in summary.items():
            print(f"{name.rjust(width)}  {_format(value)}")
    if differences:
        for name, (stored, fresh) in differences.items():
            print(f"cosim: {name}: stored {stored!r}, recomputed {fresh!r}", file=sys.stderr)
        print(f"cosim: {len(differences)} value(s) differ from {args.run_dir}/summary.json", file=sys.stderr)
        return 1
    print(f"recomputed summary matches {args.run_dir}/summary.json", file=sys.stderr)
    return 0


def command_animate(args: argparse.Namespace) -> int:
    from cosim.experiment.animate import render

    path = render(args.run_dir, args.output, fps=args.fps, every=args.every, window_m=args.window_m,
                  start_s=args.start_s, end_s=args.end_s, progress=True)
    print(f"animation written to {path}")
    return 0


def command_scenario_new(args: argparse.Namespace) -> int:
    from cosim.experiment.authoring import new_scenario_text

    output = Path(args.output)
    if output.exists() and not args.force:
        raise InputError("exists already (use --force to overwrite)", source=str(output))
    text = new_scenario_text(Path(args.net), from_edge=args.from_edge, to_edge=args.to_edge,
                             output_dir=output.parent)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(text, encoding="utf-8")
    print(f"scenario written to {output}; edit its [mission], then: cosim scenario check {output}")
    return 0


def command_scenario_check(args: argparse.Namespace) -> int:
    from cosim.experiment.authoring import check_scenario

    for line in check_scenario(Path(args.scenario)):
        print(line)
    return 0


def command_sweep(args: argparse.Namespace) -> int:
    from cosim.experiment.sweep import load_experiment, resummarise, sweep

    from cosim.experiment.sweep_options import with_sumo_options

    seeds = parse_seeds(args.seeds) if args.seeds else None
    experiment = with_sumo_options(load_experiment(args.experiment, seeds=seeds), sumo_args=args.sumo_arg or (),
                                   fcd=args.fcd)
    out = Path(args.out) if args.out else Path("results") / experiment.name
    if args.resummarise:
        table = resummarise(experiment, out)
        print(f"{len(table)} finished runs re-summarised in {out}/: summary.parquet, summary.csv")
        return 0
    scheduler = args.scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    table = sweep(experiment, out, workers=args.workers, scheduler=scheduler, retries=args.retries,
                  timeout_s=args.timeout_s, grace_s=args.grace_s)
    failed = int((table["status"] != "ok").sum())
    print(f"{len(table)} runs ({failed} failed) in {out}/: summary.parquet, summary.csv, manifest.json, runs/")
    return 1 if failed else 0


def parse_seeds(text: str) -> tuple[int, ...]:
    """``A:B`` -> A..B-1 (SUMO's runSeeds.py convention) or ``1,5,9``; InputError naming --seeds otherwise."""
    try:
        if ":" in text:
            first, stop = (int(part) for part in text.split(":"))
            seeds = tuple(range(first, stop))
        else:
            seeds = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise InputError(f"expected A:B or a comma-separated list of integers, got {text!r}", field="--seeds") from None
    if not seeds:
        raise InputError(f"{text!r} names no seed (A:B runs A..B-1)", field="--seeds")
    return seeds


def version_line() -> str:
    """cosim's version and the SUMO it drives."""
    from importlib import metadata

    from cosim import __version__
    try:
        sumo = metadata.version("eclipse-sumo")
    except metadata.PackageNotFoundError:
        sumo = "not installed"
    return f"cosim {__version__} (eclipse-sumo {sumo})"


def command_report(args: argparse.Namespace) -> int:
    from cosim.analysis.errors import ReportError
    from cosim.analysis.report import build_report

    from cosim.analysis.load import load_results
    from cosim.analysis.report import DEFAULT_MEASURES
    from cosim.experiment.progress import stderr_notes

    try:
        baseline = args.baseline
        if baseline is None:
            planners = load_results(Path(args.results_dir)).planners
            baseline = "quintic" if "quintic" in planners else planners[0]
        output = Path(args.output) if args.output else Path(args.results_dir) / "report" / "report.html"
        path = build_report(Path(args.results_dir), output, baseline=baseline,
                            measures=args.measures or DEFAULT_MEASURES, progress=stderr_notes("report"))
    except ReportError as exc:
        raise InputError(str(exc)) from None
    from cosim.analysis.report import side_files_folder
    tables = side_files_folder(Path(path), Path(args.results_dir))
    print(f"report written to {path} (its tables: {tables / 'summary.csv'}, outcome.csv, paired.csv, "
          f"failed_runs.csv, summary.json)")
    return 0


def build_parser() -> ArgumentParser:
    parser = ArgumentParser(prog="cosim", description="SUMO co-simulation traffic study tool")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors (allowed anywhere)")
    parser.add_argument("--version", action="store_true",  # handled in main, before parsing (allowed anywhere)
                        help="print cosim's version and the SUMO it drives (allowed anywhere)")
    sub = parser.add_subparsers(dest="command", parser_class=ArgumentParser, metavar="COMMAND")
    sub.required = True

    plan = sub.add_parser("plan", help="planner-only study on the paper's cases")
    plan.add_argument("case", help="lane-change-jerk, consecutive, overtaking, half-lane, ablation or intersection-avoidance")
    plan.add_argument("--planner", action="append", metavar="NAME",
                      help="planner to run (repeatable; default: all)")
    plan.add_argument("--json", action="store_true", help="print a JSON list, one object per planner")
    plan.add_argument("-o", "--out", metavar="DIR", help="write figures (PNG) and plan.json here")
    plan.add_argument("--ttc-model", choices=("clearance", "euclidean"),
                      help="safety model of ttc-double-quintic (default: the case's, clearance)")
    plan.set_defaults(handler=command_plan)

    from cosim.names import RUN_PLANNER_NAMES

    run = sub.add_parser("run", help="one closed-loop SUMO run of a scenario")
    run.add_argument("scenario", metavar="SCENARIO", help="ramp, highway, intersection or a scenario .toml file")
    run.add_argument("--planner", default="ttc-double-quintic", choices=RUN_PLANNER_NAMES, metavar="NAME",
                     help=f"lateral planner of the ego, or sumo (SUMO drives it); one of {', '.join(RUN_PLANNER_NAMES)}"
                          " (default: ttc-double-quintic)")
    run.add_argument("--density", type=float, metavar="VEH_H_LANE",
                     help="HDV density [veh/h/lane] (default: the scenario's)")
    run.add_argument("--seed", type=int, default=1, help="random seed of demand and SUMO (default 1)")
    run.add_argument("--duration", type=float, metavar="S", help="simulated seconds (default: the scenario's)")
    run.add_argument("-o", "--out", metavar="DIR", help="output folder (default results/runs/SCENARIO-PLANNER-seedN)")
    run.add_argument("--gui", action="store_true",
                     help="watch the run in sumo-gui (traci backend): the view follows the ego, its plan is drawn "
                          "ahead of it coloured by predicted TTC (green/yellow/red), its leaders and followers "
                          "are highlighted")
    run.add_argument("--gui-screenshot", type=float, action="append", metavar="S",
                     help="with --gui: save the view as OUT/gui_<S>s.png at simulation time S (repeatable)")
    run.add_argument("--style", metavar="NAME",
                     help="driving style of the ego (conservative, baseline, aggressive, emergency, adaptive, or "
                          "one the scenario defines; default: the scenario's [controller] style; docs/styles.md)")
    run.add_argument("--json", action="store_true", help="print the run summary as JSON")
    run.add_argument("--no-ego-baseline", action="store_true",
                     help="also run the same demand without the ego and report throughput_no_ego_veh_h")
    run.add_argument("--fcd", action="store_true",
                     help="write SUMO's FCD output for the ego and its 150 m neighbourhood into OUT/sumo/fcd.xml")
    run.add_argument("--sumo-arg", action="append", metavar="OPTION=VALUE",
                     help="pass an option to SUMO (repeatable), e.g. tripinfo-output=trips.xml; output files "
                          "are written into OUT/sumo/")
    run.add_argument("--ssm", action="store_true",
                     help="equip the ego with SUMO's SSM device (TTC, DRAC per step) into OUT/sumo/ssm.xml")
    run.set_defaults(handler=command_run)

    measures = sub.add_parser("measures", help="recompute a run's summary from its stored per-step logs")
    measures.add_argument("run_dir", metavar="RUN_DIR", help="a run folder written by cosim run or cosim sweep")
    measures.add_argument("--json", action="store_true", help="print the recomputed summary as JSON")
    measures.set_defaults(handler=command_measures)

    animate = sub.add_parser("animate", help="top-down animation (GIF, or MP4 where ffmpeg is installed) of a run")
    animate.add_argument("run_dir", metavar="RUN_DIR", help="a run folder written by cosim run or cosim sweep")
    animate.add_argument("-o", "--out", "--output", dest="output", required=True, help="output file: .gif (always) or .mp4 (needs ffmpeg)")
    animate.add_argument("--fps", type=int, default=10, help="frames per second (default 10)")
    animate.add_argument("--every", type=int, default=2, help="one frame every N simulation steps (default 2; "
                                                              "raised automatically to keep <= 300 frames)")
    animate.add_argument("--window-m", type=float, default=120.0, help="width of the view around the ego [m]")
    animate.add_argument("--start-s", type=float, help="first simulation time to draw [s] (default: ego departs)")
    animate.add_argument("--end-s", type=float, help="last simulation time to draw [s] (default: ego leaves)")
    animate.set_defaults(handler=command_animate)

    scenario = sub.add_parser("scenario", help="write or check a scenario file for your own network")
    scenario_sub = scenario.add_subparsers(dest="scenario_command", parser_class=ArgumentParser, metavar="ACTION")
    scenario_sub.required = True
    new = scenario_sub.add_parser("new", help="a commented starting scenario for a .net.xml or .sumocfg")
    new.add_argument("--net", required=True, metavar="FILE", help="the network (.net.xml, e.g. saved by netedit, or a .sumocfg)")
    new.add_argument("--from", dest="from_edge", metavar="EDGE", help="first edge of the ego's route")
    new.add_argument("--to", dest="to_edge", metavar="EDGE", help="last edge of the ego's route")
    new.add_argument("-o", "--out", "--output", dest="output", required=True, metavar="SCENARIO.toml", help="file to write")
    new.add_argument("--force", action="store_true", help="overwrite an existing file")
    new.set_defaults(handler=command_scenario_new)
    check = scenario_sub.add_parser("check", help="validate a scenario against its network, say what a run does")
    check.add_argument("scenario", metavar="SCENARIO.toml")
    check.set_defaults(handler=command_scenario_check)

    sweep = sub.add_parser("sweep", help="run an experiment grid (resumable; finished runs are skipped)")
    sweep.add_argument("experiment", metavar="EXPERIMENT", help="experiment file (TOML), e.g. experiments/quick.toml")
    sweep.add_argument("--workers", type=int, default=os.cpu_count() or 1, metavar="N",
                       help=f"parallel SUMO processes (default: the number of cores, {os.cpu_count() or 1} here)")
    sweep.add_argument("-o", "--out", metavar="DIR", help="results folder (default results/<experiment name>)")
    sweep.add_argument("--seeds", metavar="A:B|S,S,...",
                       help="seeds to run instead of the experiment file's: A:B is A..B-1 (as SUMO's runSeeds.py), "
                            "or a comma-separated list")
    sweep.add_argument("--scheduler", metavar="ADDRESS",
                       help="Dask distributed scheduler (e.g. tcp://host:8786; default $DASK_SCHEDULER_ADDRESS); "
                            "without it, local worker processes")
    sweep.add_argument("--sumo-arg", action="append", metavar="OPTION=VALUE",
                       help="pass an option to SUMO in every run (repeatable); outputs go to each run's sumo/")
    sweep.add_argument("--fcd", action="store_true", help="SUMO's FCD output of the ego's neighbourhood in every run")
    sweep.add_argument("--resummarise", action="store_true",
                       help="recompute every finished run's summary from its stored logs (after a measure changed; "
                            "no SUMO starts) and rewrite the tables")
    sweep.add_argument("--grace-s", type=float, default=30.0, metavar="S",
                       help="on Ctrl-C/SIGTERM: how long running runs may finish before they are killed "
                            "(default 30; a second signal kills them at once)")
    sweep.add_argument("--retries", type=int, default=0, metavar="N",
                       help="rerun a failed run up to N more times within this sweep (default 0)")
    sweep.add_argument("--timeout-s", type=float, default=None, metavar="S",
                       help="wall-time limit of one run [s]; a run over it becomes a failed row (default none)")
    sweep.set_defaults(handler=command_sweep)

    report = sub.add_parser("report", help="statistical safety report from a results folder")
    report.add_argument("results_dir", metavar="RESULTS_DIR")
    report.add_argument("-o", "--out", "--output", dest="output", default=None,
                        help="HTML file to write (default RESULTS_DIR/report/report.html; summary.csv and "
                             "summary.json with every number go beside it)")
    report.add_argument("--baseline", default=None,
                        help="planner the others are compared with (default: quintic if present)")
    report.add_argument("--measures", nargs="+", metavar="M", help="measures to report (default: headline)")
    report.set_defaults(handler=command_report)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]  # --debug works before or after the subcommand
    if "--version" in argv:  # so does --version (its SUMO version is looked up only here: --help stays fast)
        print(version_line())
        return 0
    try:
        args = build_parser().parse_args(argv)
        handler: Callable[[argparse.Namespace], int] = args.handler
        return handler(args)
    except CosimError as exc:
        if debug:
            raise
        print(f"cosim: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
