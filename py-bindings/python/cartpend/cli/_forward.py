"""Forwarding a subcommand to one of the project's Rust command-line tools.

`make py` installs `cartpend-sysid` and `cartpend-rig` (built from `sysid/`
and `rig/`) into the virtualenv's `bin/`, beside `cartpend`; the Python
command hands its arguments over unchanged, so `--help` is the tool's own.
"""

from __future__ import annotations

import os
import shutil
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
    raise ValueError(f"{name} is not installed: run `make py` (it builds it and puts it beside `cartpend`)")


def forward(name: str, argv: list[str]) -> int:
    """Runs the tool with `argv`; its exit status is ours."""
    tool = find_tool(name)
    try:
        return subprocess.call([tool, *argv], env=os.environ.copy())
    except KeyboardInterrupt:  # the tool got the signal too and stops safely
        return 130
