"""Command line: ``synergy-pin <command> ...`` (edge module).

Errors that are the user's to fix print as one line on stderr and exit with
status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any, Callable, Sequence


from . import __version__, progress
from .exceptions import InvalidInputError, SynergyPinError

Handler = Callable[[argparse.Namespace], int]

_SIGNAL_HELP = (
    "exploration signals: 'random' (low-passed uniformly random torques around the holding "
    "torque), 'minimum-jerk' (torques that move the hand along minimum-jerk straight lines), "
    "or a .npy file of torques shaped (K, N+1, nv) [N·m]"
)


# ------------------------------------------------------------------ arguments
class _Parser(argparse.ArgumentParser):
    """Usage errors as one line (like every other error), exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"synergy-pin: error: {message} (see '{self.prog} --help')\n")


def _float(text: str) -> float:
    """A number; its range is checked by the command (so the message names the option)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    return v


def _add_common(p: argparse.ArgumentParser, seed: bool = True) -> None:
    if seed:
        p.add_argument("--seed", type=int, default=0, help="seed for every random draw (default: 0)")
    p.add_argument("--quiet", action="store_true", help="no progress bars or status lines")


def _add_robot(p: argparse.ArgumentParser, default: str | None = "planar_arm_2dof") -> None:
    p.add_argument(
        "--robot",
        default=default,
        metavar="URDF|NAME",
        help="a URDF file, a bundled model (planar_arm_2dof, planar_arm_3dof) or an example-robot-data "
        "arm (ur5, panda, kinova, z1, ...)" + (f"; default: {default}" if default else ""),
    )
    p.add_argument("--end-effector", metavar="FRAME", help="frame to reach with (default: the model's hand/tool frame)")
    p.add_argument(
        "--lock", nargs="+", metavar="JOINT", default=None,
        help="joints to freeze at their start value (e.g. gripper fingers); default: the model's own list",
    )
    p.add_argument(
        "--span", type=float, metavar="RAD",
        help="work within q0 ± RAD on every joint (exploration, development grid, held-out reaches); "
        "default: the model's own (the whole joint range for the bundled planar arms)",
    )


def _add_reaches(p: argparse.ArgumentParser, no_verify_help: str) -> None:
    """Arguments shared by the commands that solve reaches with a saved set."""
    p.add_argument("--synergies", required=True, metavar="FILE.npz", help="a set written by 'synergy-pin synthesize'")
    p.add_argument("--target", nargs="+", action="append", metavar="X",
                   help="hand target X Y [Z] in metres; repeat for several reaches")
    p.add_argument("--joint-target", nargs="+", action="append", metavar="Q",
                   help="joint target, one value per joint [rad | m]; repeatable")
    _add_robot(p, default=None)
    p.add_argument("--adapt", action="store_true",
                   help="if --robot differs from the set's body, re-derive Φ = D_new(Θ) instead of refusing")
    p.add_argument("--no-verify", action="store_true", help=no_verify_help)


def _load_robot(args: argparse.Namespace) -> Any:
    from .robot import Robot

    return Robot.load(args.robot, end_effector=args.end_effector, locked_joints=args.lock, workspace_span=args.span)


# ------------------------------------------------------------------- commands
def _cmd_synthesize(args: argparse.Namespace) -> int:
    from .fileio import check_writable
    from .signals import kinds
    from .storage import save
    from .synthesis import DevelopmentSettings, Exploration, synthesize
    from .validation import count, positive

    positive("--target-error", args.target_error)
    count("--max-synergies", args.max_synergies, 1)
    count("--n-explore", args.n_explore, 1)
    count("--grid", args.grid, 4)
    out = check_writable(args.out)
    robot = _load_robot(args)
    progress.status(f"robot {robot.source}: {robot.nv} joints, end effector '{robot.end_effector}'")
    kind, path = (args.signals, None) if args.signals in kinds() else ("file", args.signals)
    exploration = Exploration(kind, args.n_explore, args.duration, args.steps, path)
    development = DevelopmentSettings(args.target_error, args.max_synergies, args.grid)
    bar = progress.bar(args.max_synergies, "synthesizing synergies")

    def on_stage(stage: str) -> None:
        if stage == "explore":
            progress.status(f"exploring with {args.signals} signals ({args.steps} steps, T = {args.duration:g} s)")

    def on_step(step: Any) -> None:
        bar.n = step.n_synergies
        bar.set_postfix_str(f"mean err_P {step.mean_error:.2e}")
        bar.refresh()

    try:
        result = synthesize(robot, exploration, development, seed=args.seed, on_stage=on_stage, on_step=on_step)
    finally:
        bar.close()
    save(result.synergies, out)
    dev, sig = result.development, result.signals
    s = dev.summary()
    print(
        f"{s['n_synergies']} synergies from {sig.n_signals} {sig.kind} signals: mean projection error "
        f"{s['mean_err_projection']:.2e} (max {s['max_err_projection']:.2e}) over {s['grid_size']} workspace targets"
        + ("" if dev.converged else f" — target {args.target_error:g} not reached within {args.max_synergies} synergies")
    )
    assert result.held_out is not None
    held = result.held_out.record()
    print(
        f"held-out reaches ({held['n_targets']}): err_forward_ee mean {held['err_forward_ee_mean']:.2e} m, "
        f"max {held['err_forward_ee_max']:.2e} m; err_projection mean {held['err_projection_mean']:.2e}"
    )
    print(f"wrote {out}")
    return 0


def _targets(args: argparse.Namespace) -> tuple[list[list[float]], list[list[float]]]:
    ee = [list(map(float, t)) for t in (args.target or [])]
    jt = [list(map(float, t)) for t in (args.joint_target or [])]
    if not ee and not jt:
        raise InvalidInputError("give at least one --target X Y [Z] or --joint-target Q1 ... Qn")
    for t in ee:
        if len(t) not in (2, 3):
            raise InvalidInputError(f"--target takes 2 or 3 coordinates in metres, got {len(t)}")
    return ee, jt


def _solve_requested(args: argparse.Namespace) -> tuple[Any, list[Any]]:
    """Load ``--synergies`` (with ``--robot``/``--adapt``) and solve every requested target."""
    from .storage import load
    from .tasks import HandReach, JointReach

    ee, jt = _targets(args)
    robot = _load_robot(args) if args.robot else None
    syn = load(args.synergies, robot, adapt=args.adapt)
    tasks = [HandReach(p) for p in ee] + [JointReach(q) for q in jt]
    return syn, syn.solve_many(tasks, verify=not args.no_verify)


def _cmd_solve(args: argparse.Namespace) -> int:
    from .fileio import check_writable
    from .storage import save_solutions

    _targets(args)
    out = check_writable(args.out) if args.out else None
    syn, sols = _solve_requested(args)
    if args.json:
        print(json.dumps([s.to_dict() for s in sols], indent=2))
    else:
        print(f"{syn.n_synergies} synergies, T = {syn.duration:g} s, robot {syn.robot.source}")
        head = f"{'target [m]':<28}{'err_I':>11}{'err_P':>11}{'err_F':>11}{'err_F hand':>12}"
        print(head)
        print("-" * len(head))
        for s in sols:
            tgt = "(" + ", ".join(f"{c:.3f}" for c in s.ee_target) + ")"
            fmt = lambda v: "—" if v is None else f"{v:.2e}"  # noqa: E731
            print(f"{tgt:<28}{fmt(s.err_interpolation):>11}{fmt(s.err_projection):>11}"
                  f"{fmt(s.err_forward):>11}{fmt(s.err_forward_ee):>12}")
        print("units: err_I [rad, rad/s], err_P [N·m·s^½], err_F [rad, rad/s], err_F hand [m, m/s]")
    if out is not None:
        save_solutions(out, sols)
        if not args.json:
            print(f"wrote {out} (torques, planned and simulated trajectories; errors columns I, P, F, F hand)")
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    import time

    from . import viewer

    _targets(args)
    if args.html:
        from .fileio import check_writable

        check_writable(args.html)
    syn, sols = _solve_requested(args)
    for s in sols:
        f = "not simulated" if s.err_forward_ee is None else f"err_F at the hand {s.err_forward_ee:.2e} m"
        progress.status(f"reach to ({', '.join(f'{c:.3f}' for c in s.ee_target)}): err_P {s.err_projection:.2e}, {f}")
    if args.html:
        path = viewer.replay(syn.robot, sols, args.html, fps=args.fps, open_browser=args.open)
        print(f"wrote {path} ({len(sols)} reach{'es' if len(sols) > 1 else ''}; open it in a browser, no server needed)")
        return 0
    url = viewer.replay(syn.robot, sols, None, fps=args.fps, open_browser=args.open)
    print(f"open {url} in a browser to watch {len(sols)} reach{'es' if len(sols) > 1 else ''}; Ctrl-C stops the server",
          flush=True)
    try:
        if args.serve_for is not None:
            time.sleep(max(0.0, args.serve_for))
        else:
            while True:
                time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.close(url)
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .fileio import ensure_dir
    from .reproduce import adaptation, figures, format_adaptation, format_figures, format_table1, table1

    out = ensure_dir(args.out)
    if args.what == "adaptation":
        summary = adaptation(out, seed=args.seed, workers=args.workers)
        print(format_adaptation(summary))
        print(f"wrote {out / 'fig6_adaptation.png'}, {out / 'adaptation.json'} and the study in "
              f"{out / 'adaptation_study'}/ ({summary['seconds']:.0f} s)")
        return 0
    tab = None
    if args.what in ("table1", "all"):
        tab = table1(out, seed=args.seed)
        print(format_table1(tab))
        print(f"wrote {out / 'table1.json'}")
    if args.what in ("figures", "all"):
        summary = figures(out, seed=args.seed, table=tab)
        print(format_figures(summary))
        print(f"wrote figures and numbers to {out}/ (fig1_exploration, fig2_development, fig3_subsets, "
              "development.json, subsets.json, planar_arm_synergies.npz)")
    return 0


def _cmd_adapt(args: argparse.Namespace) -> int:
    from .fileio import check_writable
    from .storage import load, read_metadata, save

    out = check_writable(args.out)
    robot = _load_robot(args)
    old = read_metadata(args.synergies)["robot"]["fingerprint"]
    syn = load(args.synergies, robot, adapt=True)
    save(syn, out)
    print(f"re-derived {syn.n_synergies} synergies for '{robot.source}' (fingerprint {old} -> {robot.fingerprint}): "
          f"Φ = D_new(Θ); wrote {out}")
    return 0


def _cmd_info(args: argparse.Namespace) -> int:
    from .storage import read_metadata

    meta = read_metadata(args.synergies)
    if args.json:
        print(json.dumps(meta, indent=2))
        return 0
    r = meta["robot"]
    info = meta.get("info", {})
    print(f"{args.synergies}: {meta['n_synergies']} synergies, T = {meta['duration']:g} s, N = {meta['n_steps']}")
    print(f"robot: {r['source']} ({r['nv']} joints, end effector '{r['end_effector']}', fingerprint {r['fingerprint']})")
    if "exploration" in info:
        ex = info["exploration"]
        print(f"exploration: {ex.get('n_signals')} {ex.get('kind')} signals, seed {ex.get('seed')}")
    if "development" in info:
        d = info["development"]
        print(f"development: mean err_P {d['mean_err_projection']:.2e} over {d['grid_size']} targets "
              f"(target {d['target_error']:g})")
    if "held_out" in info:
        h = info["held_out"]
        print(f"held-out: err_forward_ee mean {h['err_forward_ee_mean']:.2e} m, max {h['err_forward_ee_max']:.2e} m")
    return 0


def _cmd_study(args: argparse.Namespace) -> int:
    from .study import load_study, run_study
    from .validation import count

    if args.workers is not None:
        count("--workers", args.workers, 1)
    if args.workers is not None and args.scheduler:
        raise InvalidInputError("give --workers (a local cluster) or --scheduler (an existing one), not both")
    study = load_study(args.study)
    where = args.scheduler or ("a local cluster of " + (f"{args.workers} workers" if args.workers
                                                         else "one worker per core"))
    progress.status(f"study '{study.name}': {len(study.cells)} cells on {where}; records in {args.out}")
    run = run_study(study, args.out, workers=args.workers, scheduler=args.scheduler, keep_sets=args.keep_sets,
                    retry_failed=args.retry_failed)
    print(f"study '{study.name}': {run.total} cells, {run.ran} run now, {run.skipped} already recorded, "
          f"{run.failed} failed; records in {run.folder / 'records.jsonl'}")
    for line in run.errors[:10]:
        print(f"  failed: {line}", file=sys.stderr)
    if len(run.errors) > 10:
        print(f"  ... and {len(run.errors) - 10} more failed cells", file=sys.stderr)
    if args.report:
        _print_report(args.out)
    return 1 if run.failed else 0


def _print_report(folder: str) -> None:
    from .study import write_report

    files = write_report(folder)
    page = next(f for f in files if f.name == "README.md")
    print(f"wrote the report ({len(files)} files: tables as Markdown and CSV, plots as PNG): {page}")


def _cmd_study_report(args: argparse.Namespace) -> int:
    from pathlib import Path

    if not Path(args.folder).is_dir():
        raise InvalidInputError(f"'{args.folder}' is not a folder; give the --out folder of 'synergy-pin study'")
    _print_report(args.folder)
    return 0


# ---------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="synergy-pin",
        description="Motor synergies for point-to-point reaching with any URDF arm (built on Pinocchio).",
    )
    parser.add_argument("--version", action="version", version=f"synergy-pin {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)

    syn = sub.add_parser(
        "synthesize",
        help="explore, then synthesize a small synergy set by proto-task reduction",
        description="Explore the arm with many signals, then grow a reduced synergy set: proto-tasks are "
        "added where the projection error over the workspace is highest, until the mean error is below "
        "--target-error or --max-synergies is reached. Writes the set (.npz with JSON metadata).",
    )
    _add_robot(syn)
    syn.add_argument("--signals", default="random", metavar="random|minimum-jerk|FILE.npy", help=_SIGNAL_HELP + " (default: random)")
    syn.add_argument("--n-explore", type=int, default=90, metavar="K", help="number of exploration signals (ignored for a .npy file; default: 90)")
    syn.add_argument("--duration", type=_float, default=1.0, metavar="T", help="reach duration T in seconds (default: 1)")
    syn.add_argument("--steps", type=int, default=1000, metavar="N", help="time steps per reach (default: 1000)")
    syn.add_argument("--target-error", type=_float, default=1e-3, metavar="E",
                     help="stop when the mean projection error over the workspace grid is below E [N·m·s^½] (default: 1e-3)")
    syn.add_argument("--max-synergies", type=int, default=12, metavar="M", help="stop at M synergies at the latest (default: 12)")
    syn.add_argument("--grid", type=int, default=900, metavar="G", help="number of workspace targets the error is measured on (default: 900)")
    syn.add_argument("--out", required=True, metavar="FILE.npz", help="where to write the synergy set")
    _add_common(syn)
    syn.set_defaults(handler=_cmd_synthesize)

    sol = sub.add_parser(
        "solve",
        help="solve reaches with a saved synergy set and print the four errors",
        description="Solve point-to-point reaches from the set's start posture, at rest at both ends, by "
        "mixing its synergies. Prints the interpolation, projection and forward errors (joints and hand).",
    )
    _add_reaches(sol, "skip the forward simulation (err_F is then not computed)")
    sol.add_argument("--json", action="store_true", help="print the solutions as JSON")
    sol.add_argument("--out", metavar="FILE.npz", help="also write torques and trajectories to this file")
    _add_common(sol, seed=False)
    sol.set_defaults(handler=_cmd_solve)

    rp = sub.add_parser(
        "replay",
        help="watch solved reaches in the browser (live meshcat server, or a standalone HTML file)",
        description="Solve reaches with a saved synergy set and replay them in meshcat: the arm, the target "
        "and the hand path, one reach after another. Without --html a viewer server starts on 127.0.0.1 and "
        "its URL is printed; with --html a self-contained file is written that opens offline.",
    )
    _add_reaches(rp, "show the planned trajectory instead of simulating the synergy controller")
    rp.add_argument("--html", metavar="FILE.html", help="write a standalone offline replay here instead of starting a server")
    rp.add_argument("--fps", type=float, default=30.0, help="animation frames per second of simulated time (default: 30)")
    rp.add_argument("--open", action="store_true", help="also open the replay in the system's web browser")
    rp.add_argument("--serve-for", type=float, metavar="SECONDS", help="stop the live server after SECONDS (default: run until Ctrl-C)")
    _add_common(rp, seed=False)
    rp.set_defaults(handler=_cmd_replay)

    rep = sub.add_parser(
        "reproduce",
        help="regenerate the paper's results on the bundled planar arm",
        description="Regenerate the paper's results on the bundled planar arm (models/planar_arm_2dof.urdf).",
    )
    rep.add_argument(
        "what",
        choices=["table1", "figures", "all", "adaptation"],
        help="table1: maximum errors of the full exploration sets (100 minimum-jerk, 90 random signals) on 13 "
        "circle targets; figures: Figures 1-3 (exploration, development, random subsets and PCA) with the "
        "numbers behind them; all: both (about 10 s); adaptation: the body-adaptation study "
        "(studies/adaptation.toml) on a local Dask cluster and Figure 6 (1-2 minutes on 2 cores)",
    )
    rep.add_argument("--workers", type=int, metavar="N",
                     help="adaptation: local cluster size (default: one worker per core)")
    rep.add_argument("--out", required=True, metavar="DIR", help="folder for the results (created if missing)")
    _add_common(rep)
    rep.set_defaults(handler=_cmd_reproduce)

    ad = sub.add_parser(
        "adapt",
        help="re-derive a saved set's synergies for a changed body: Φ = D_new(Θ)",
        description="Keep the dynamic responses Θ of a saved set and recompute its synergies with the "
        "dynamics of another body (the paper's synergies that evolve with the body).",
    )
    ad.add_argument("--synergies", required=True, metavar="FILE.npz", help="the saved set")
    _add_robot(ad, default=None)
    ad.add_argument("--out", required=True, metavar="FILE.npz", help="where to write the adapted set")
    _add_common(ad, seed=False)
    ad.set_defaults(handler=_cmd_adapt)

    st = sub.add_parser(
        "study",
        help="run a study (a sweep of synthesize over robots, bodies, exploration, seeds) on Dask",
        description="Run every cell of a study file (TOML; see studies/quick.toml) as a Dask task: synthesize, "
        "then evaluate on held-out reaches. Each finished cell is appended at once to DIR/records.jsonl; "
        "a rerun skips the recorded cells, so an interrupted study resumes where it stopped. A failed cell "
        "is recorded with its error and does not stop the others. Exit status 1 when a cell failed.",
    )
    st.add_argument("study", metavar="STUDY.toml", help="the study file")
    st.add_argument("--out", required=True, metavar="DIR", help="folder for the records, sets and report (created if missing)")
    st.add_argument("--workers", type=int, metavar="N",
                    help="size of the embedded local cluster: N single-threaded worker processes (default: one per core)")
    st.add_argument("--scheduler", metavar="tcp://HOST:8786", help="use the Dask scheduler at this address instead of a local cluster")
    st.add_argument("--keep-sets", action="store_true", help="also save each cell's synergy set to DIR/sets/CELL_ID.npz")
    st.add_argument("--retry-failed", action="store_true", help="run the cells recorded as failed again")
    st.add_argument("--report", action="store_true", help="then write the report (as 'synergy-pin study-report DIR')")
    _add_common(st, seed=False)
    st.set_defaults(handler=_cmd_study)

    sr = sub.add_parser(
        "study-report",
        help="tables (Markdown, CSV) and plots (PNG) of a study folder",
        description="Summarize the records of a study folder into DIR/report/: one row per cell, the spread over "
        "seeds, synergies against exploration size, the per-arm comparison, landing error against synergy "
        "count and, for adaptation studies, Figure 6.",
    )
    sr.add_argument("folder", metavar="DIR", help="the --out folder of 'synergy-pin study'")
    sr.set_defaults(handler=_cmd_study_report)

    inf = sub.add_parser("info", help="describe a saved synergy set", description="Print a saved set's metadata.")
    inf.add_argument("synergies", metavar="FILE.npz")
    inf.add_argument("--json", action="store_true", help="print the full metadata as JSON")
    inf.set_defaults(handler=_cmd_info)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "quiet", False):
        progress.DISABLE = True
    if args.command == "adapt" and not args.robot:
        parser.error("adapt needs --robot (the new body)")
    handler: Handler = args.handler
    try:
        return handler(args)
    except SynergyPinError as exc:
        msg = " ".join(str(exc).split())
        print(f"synergy-pin: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("synergy-pin: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
