"""``omni-humanoid``: the harness command line.

Each subcommand is one ``_cmd_<name>(args) -> int`` function plus one entry in
:data:`SUBCOMMANDS` that adds its arguments; :func:`main` builds the parser from that table.
Exit codes: 0 success, 1 the command ran but its goal failed (e.g. goals not reached),
2 bad input (missing directory, not a bag), reported as one line on stderr.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from omni_humanoid_tools.errors import BagInputError

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2


def _cmd_analyze(args: argparse.Namespace) -> int:
    from omni_humanoid_tools.analysis import analyze, format_metrics

    metrics = analyze(args.bag_dir)
    print(format_metrics(metrics))
    print(f"wrote {Path(args.bag_dir) / 'metrics.json'} and {Path(args.bag_dir) / 'figures'}/")
    return EXIT_OK


def _cmd_compare(args: argparse.Namespace) -> int:
    from omni_humanoid_tools.comparison import compare

    table = compare(args.bag_dirs, out=args.out)
    print(table.render())
    if args.out is not None:
        print(f"wrote {args.out}")
    return EXIT_OK


def _cmd_recover(args: argparse.Namespace) -> int:
    from omni_humanoid_tools.bag_recovery import recover

    print(recover(args.bag_dir).summary())
    return EXIT_OK


def _add_bag_dir(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag_dir", type=Path, help="a recorded bag directory")


def _add_compare(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag_dirs", type=Path, nargs="+", help="bag directories to compare")
    parser.add_argument(
        "--out", type=Path, default=None,
        help="overlay figure of every bag's path (PNG); default: none",
    )


@dataclass(frozen=True)
class Subcommand:
    """One subcommand: its help line, how it adds its arguments, and what it runs."""

    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


#: Every subcommand; adding one is a ``_cmd_`` function and a line here.
SUBCOMMANDS: dict[str, Subcommand] = {
    "analyze": Subcommand(
        "metrics.json and figures/ of a recorded bag", _add_bag_dir, _cmd_analyze
    ),
    "compare": Subcommand(
        "side-by-side metrics of several bags (e.g. cascade vs pid)", _add_compare, _cmd_compare
    ),
    "recover": Subcommand(
        "make a bag whose recorder was killed readable again", _add_bag_dir, _cmd_recover
    ),
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand of :data:`SUBCOMMANDS`."""
    parser = argparse.ArgumentParser(
        prog="omni-humanoid", description="omni_humanoid harness: analyse and compare runs"
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, command in SUBCOMMANDS.items():
        child = sub.add_parser(name, help=command.help, description=command.help)
        command.add_arguments(child)
        child.set_defaults(func=command.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` (default: ``sys.argv[1:]``), run the subcommand, return the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on usage errors, 0 for --help
        return int(exc.code or 0)
    try:
        return int(args.func(args))
    except BagInputError as exc:
        print(f"omni-humanoid {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
