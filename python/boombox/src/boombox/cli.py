"""The ``boombox`` command: dataset, train, evaluate, baselines, experiment, transfer, report, export."""

from __future__ import annotations

import argparse
import importlib
import logging
import shlex
import sys
from collections.abc import Sequence

# One module per subcommand, in the order `boombox --help` lists them.
SUBCOMMANDS = ("dataset", "train", "evaluate", "baselines", "experiment", "transfer", "report", "export")


def command_line() -> str | None:
    """The ``boombox ...`` command line this process runs (for a record of what made a result), or None
    when it was not started as ``boombox``."""
    if not sys.argv or not sys.argv[0].endswith("boombox"):
        return None
    return "boombox " + " ".join(shlex.quote(a) for a in sys.argv[1:])


def build_parser() -> argparse.ArgumentParser:
    """The parser of every subcommand."""
    parser = argparse.ArgumentParser(prog="boombox", description=__doc__)
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f"boombox.commands.{name}").add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Runs one subcommand; its exit status. Bad input ends with a one-line message and status 2."""
    args = build_parser().parse_args(argv)
    level = logging.DEBUG if args.verbose else logging.INFO
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args))
    except (ValueError, OSError) as err:
        print(f"boombox {args.command}: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"boombox {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
