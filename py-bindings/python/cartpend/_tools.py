"""The Rust command-line tools as the wheel's console scripts (`cartpend-sysid`, `cartpend-rig`).

Each runs the tool's own `main` inside the extension (`_core.run_tool`), in a process of its
own, as the binary would run: Ctrl-C ends it as it ends the binary (Python's KeyboardInterrupt
handler is put back to the default first: the Rust code does not return to Python until the
tool ends), and the rig tool installs its own handlers that stop the loop safely on SIGINT,
SIGTERM and SIGHUP and asks the kernel for SIGTERM when its parent dies.
"""

from __future__ import annotations

import signal
import sys

from cartpend import _core


def _run(name: str) -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    sys.stdout.flush()
    sys.exit(_core.run_tool(name, [name, *sys.argv[1:]]))


def sysid() -> None:
    """`cartpend-sysid`."""
    _run("cartpend-sysid")


def rig() -> None:
    """`cartpend-rig`."""
    _run("cartpend-rig")
