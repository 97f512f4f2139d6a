"""Command line: ``synergy-pin <command> ...`` (edge module).

Errors that are the user's to fix print as one line on stderr and exit with
status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable, Sequence

from . import __version__, progress
from .exceptions import SynergyPinError

Handler = Callable[[argparse.Namespace], int]


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, default=0, help="seed for every random draw (default: 0)")
    p.add_argument("--quiet", action="store_true", help="no progress bars or status lines")


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .reproduce import format_table1, table1

    if args.what == "table1":
        res = table1(args.out, seed=args.seed)
        print(format_table1(res))
        print(f"wrote {args.out}/table1.json")
        return 0
    raise SynergyPinError(f"unknown reproduction '{args.what}'")  # pragma: no cover - argparse choices


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="synergy-pin",
        description="Motor synergies for point-to-point reaching with any URDF arm (built on Pinocchio).",
    )
    parser.add_argument("--version", action="version", version=f"synergy-pin {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    rep = sub.add_parser(
        "reproduce",
        help="regenerate the paper's results on the bundled planar arm",
        description="Regenerate the paper's results on the bundled planar arm (models/planar_arm_2dof.urdf).",
    )
    rep.add_argument(
        "what",
        choices=["table1"],
        help="table1: maximum interpolation, projection and forward errors of the full exploration sets "
        "(100 minimum-jerk and 90 random signals) on 13 circle targets",
    )
    rep.add_argument("--out", required=True, metavar="DIR", help="folder for the results (created if missing)")
    _add_common(rep)
    rep.set_defaults(handler=_cmd_reproduce)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "quiet", False):
        progress.DISABLE = True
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
