"""`cartpend virtual-rig`: the simulator behind the rig's wire protocol (the Rust `cartpend-rig`)."""

from __future__ import annotations

import argparse

from cartpend.cli._forward import forward

NAME = "virtual-rig"
HELP = "serve the simulator behind the rig protocol in real time, with fault injection (see --help)"
DESCRIPTION = HELP
ADD_HELP = False


def add_arguments(p) -> None:
    p.add_argument("argv", nargs=argparse.REMAINDER, help="arguments of cartpend-rig virtual-rig")


def run(args) -> int:
    return run_argv(list(args.argv))


def run_argv(argv: list[str]) -> int:
    return forward("cartpend-rig", ["virtual-rig", *argv])
