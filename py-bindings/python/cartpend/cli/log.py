"""`cartpend log`: read rig logs; `cartpend log export LOG --csv OUT` writes the sim-vs-real CSV."""

from __future__ import annotations

import argparse

from cartpend.cli._forward import forward

NAME = "log"
HELP = "rig run logs: `export LOG --csv OUT` (t,u,x,theta,...), `info LOG` (see --help)"
DESCRIPTION = HELP
ADD_HELP = False


def add_arguments(p) -> None:
    p.add_argument("argv", nargs=argparse.REMAINDER, help="arguments of cartpend-rig log")


def run(args) -> int:
    return run_argv(list(args.argv))


def run_argv(argv: list[str]) -> int:
    return forward("cartpend-rig", ["log", *(argv or ["--help"])])
