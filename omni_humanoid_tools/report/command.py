"""The ``omni-humanoid report`` subcommand: its arguments and what it runs."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from omni_humanoid_tools.errors import BagInputError

#: The repository the report belongs to: the checkout this package runs from.
ROOT = Path(__file__).resolve().parents[2]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``report [--make [NAME ...]] [--store NAME PATH ...] [--check] [--work DIR]``."""
    parser.add_argument("--make", nargs="*", metavar="NAME", default=None,
                        help="make the plan's measurements first (all, or the named records; "
                             "see --list), then write the pages")
    parser.add_argument("--store", nargs="+", metavar=("NAME", "PATH"), default=None,
                        help="store the record NAME from an existing run or sweep folder, "
                             "or from bench JSON files, then write the pages")
    parser.add_argument("--commit", default=None,
                        help="with --store: the commit whose code made the measurement "
                             "(default: this checkout's HEAD)")
    parser.add_argument("--list", action="store_true",
                        help="print the plan: each record's name and command")
    parser.add_argument("--check", action="store_true",
                        help="only check that docs/results.md, docs/performance.md and the "
                             "README's results are current with docs/runs (exit 1 if not)")
    parser.add_argument("--work", type=Path, default=Path("bags") / "report",
                        help="folder for the runs --make makes (default: bags/report)")


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; 0 success, 1 stale pages (--check), 2 bad input."""
    from omni_humanoid_tools.report.make import make
    from omni_humanoid_tools.report.pages import stale_pages, write_pages
    from omni_humanoid_tools.report.records import plan, store

    entries = {e.name: e for e in plan(ROOT)}
    if args.list:
        for entry in entries.values():
            print(f"{entry.name}: {entry.command}" + (f" (x{entry.repeat})"
                                                      if entry.repeat > 1 else ""))
        return 0
    if args.check:
        stale = stale_pages(ROOT)
        for name in stale:
            print(f"{name} is not current: run omni-humanoid report", file=sys.stderr)
        return 1 if stale else 0
    if args.store is not None:
        name, *paths = args.store
        if name not in entries or not paths:
            raise BagInputError(f"--store NAME PATH...: NAME is one of {', '.join(entries)}")
        print(f"wrote {store(entries[name], [Path(p) for p in paths], ROOT, args.commit)}")
    if args.make is not None:
        unknown = [n for n in args.make if n not in entries]
        if unknown:
            raise BagInputError(f"--make: unknown record {unknown[0]!r} (see --list)")
        chosen = [entries[n] for n in args.make] or list(entries.values())
        make(chosen, args.work.resolve(), ROOT)
    for path in write_pages(ROOT):
        print(f"wrote {path}")
    return 0
