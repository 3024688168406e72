"""`cartpend sysid`: sim-vs-real identification (the Rust `cartpend-sysid` tool)."""

from __future__ import annotations

from cartpend.cli._forward import forward, forwarding

NAME = "sysid"
HELP = "find where model and measurements disagree, name the missing effect, fit it (see `cartpend sysid --help`)"
DESCRIPTION = HELP
#: Arguments go to the tool unparsed, `--help` included.
ADD_HELP = False

_SUBCOMMANDS = {"fit", "synth", "design", "report-tables", "help", "-h", "--help", "-V", "--version"}

add_arguments, _, _ = forwarding("cartpend-sysid")


def run_argv(argv: list[str]) -> int:
    # `cartpend sysid --data LOG --model P --out DIR` is `cartpend-sysid fit ...`.
    if not argv or argv[0] not in _SUBCOMMANDS:
        argv = ["fit", *argv] if argv else ["--help"]
    return forward("cartpend-sysid", argv)


def run(args) -> int:
    return run_argv(list(args.argv))
