"""The `cartpend` command.

Each subcommand is a module of this package with

    NAME = "effects"                      # the subcommand
    HELP = "one line for `cartpend --help`"
    def add_arguments(parser): ...         # its options (argparse)
    def run(args) -> int: ...              # exit status

and is listed in `SUBCOMMANDS` below; that is all it takes to add one.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from cartpend import __version__

#: Modules of `cartpend.cli`, one per subcommand, in `--help` order.
SUBCOMMANDS = ["effects", "profile", "lqr", "bench", "train", "sweep", "eval", "export", "sysid", "virtual-rig", "deploy", "log"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cartpend",
        description="The cart-pendulum rig of the report, simulated: catalog, profiles and tools.",
    )
    parser.add_argument("--version", action="version", version=f"cartpend {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in SUBCOMMANDS:
        mod = importlib.import_module(f"cartpend.cli.{name.replace('-', '_')}")
        p = sub.add_parser(
            mod.NAME,
            help=mod.HELP,
            description=getattr(mod, "DESCRIPTION", mod.HELP),
            add_help=getattr(mod, "ADD_HELP", True),
        )
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run, _parser=p)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in SUBCOMMANDS:
        mod = importlib.import_module(f"cartpend.cli.{argv[0].replace('-', '_')}")
        if hasattr(mod, "run_argv"):
            # A forwarding subcommand: its tool parses every argument, --help too.
            return int(mod.run_argv(argv[1:]) or 0)
    parser = build_parser()
    if argv and argv[0].startswith("-") and argv[0] not in ("-h", "--help", "--version"):
        parser.error(f"unrecognized option {argv[0]!r}: options follow a command; commands: {', '.join(SUBCOMMANDS)}")
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except (ValueError, TypeError) as e:
        print(f"cartpend {args.command}: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # pragma: no cover - e.g. `| head`
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
