"""Forwarding a subcommand to one of the project's Rust command-line tools.

`cartpend-sysid` and `cartpend-rig` are console scripts of the package, beside
`cartpend` in the virtualenv's `bin/` (`pip install` of the wheel, or `make py`,
puts them there): each runs its tool's own `main` inside the extension
(`cartpend._tools`), in a process of its own. The Python command hands its
arguments over unchanged, so `--help` is the tool's own.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path


def find_tool(name: str) -> str:
    """Path of a Rust tool: next to this interpreter first, then on PATH."""
    here = Path(sys.executable).parent / name
    if here.exists():
        return str(here)
    found = shutil.which(name)
    if found:
        return found
    raise ValueError(f"{name} is not installed: it is a console script of the cartpend package; "
                     f"reinstall it (`pip install cartpend-*.whl`, or `make py` in a checkout)")


#: Signals that stop a forwarded tool safely, and the one it is sent for each: SIGINT, SIGTERM and
#: SIGHUP as they are (`cartpend-rig` stops safely on them, as on Ctrl-C); SIGQUIT, SIGALRM and
#: SIGUSR1, whose default would end this process and leave the tool to the kernel's parent-death
#: SIGTERM, as SIGTERM at once.
PASSED = {signal.SIGINT: signal.SIGINT, signal.SIGTERM: signal.SIGTERM, signal.SIGHUP: signal.SIGHUP,
          signal.SIGQUIT: signal.SIGTERM, signal.SIGALRM: signal.SIGTERM, signal.SIGUSR1: signal.SIGTERM}


def forward(name: str, argv: list[str]) -> int:
    """Runs the tool with `argv`; its exit status is ours. Each signal of
    `PASSED` sent to this process is passed on to the tool, which stops
    safely, and waited for: a terminal's Ctrl-C reaches both, but `kill
    -INT` of this process alone (or `Popen.send_signal`) reaches only this
    one, and was swallowed before (issue 34). If this process is killed
    outright, the tool gets SIGTERM from the kernel (it asks for
    PR_SET_PDEATHSIG) and stops all the same. A signal ignored here (SIGINT
    in a shell's background job) stays ignored."""
    tool = find_tool(name)
    proc = subprocess.Popen([tool, *argv], env=os.environ.copy())
    old = {}
    for sig, sent in PASSED.items():
        if signal.getsignal(sig) is signal.SIG_IGN:
            continue
        old[sig] = signal.signal(sig, lambda _s, _f, sent=sent: proc.poll() is None and proc.send_signal(sent))
    try:
        return proc.wait()
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def forwarding(tool: str, *prefix: str, empty: tuple[str, ...] = ()):
    """The `add_arguments`, `run` and `run_argv` of a subcommand that hands
    its arguments to `tool prefix...` (with `empty` when it gets none)."""
    def add_arguments(p) -> None:
        p.add_argument("argv", nargs=argparse.REMAINDER, help=f"arguments of {tool} {' '.join(prefix)}")

    def run_argv(argv: list[str]) -> int:
        return forward(tool, [*prefix, *(argv or empty)])

    def run(args) -> int:
        return run_argv(list(args.argv))

    return add_arguments, run, run_argv
