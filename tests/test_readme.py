"""The README's Python example runs as printed (issue 35: `cartpend.sb3` after a bare
`import cartpend` raised AttributeError)."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), re.S)


def test_the_readmes_python_example_runs_as_printed(tmp_path, monkeypatch):
    blocks = python_blocks()
    assert blocks, "README.md has no ```python block"
    monkeypatch.chdir(tmp_path)  # whatever it writes (a RigEnv's log folder) goes here
    for code in blocks:
        scope: dict = {}
        exec(compile(code, str(README), "exec"), scope)
        made = [v for v in scope.values() if hasattr(v, "close") and hasattr(v, "reset")]
        assert made, "the example makes no environment"
        for env in made:
            env.close()


def test_the_submodules_are_reached_from_a_bare_import():
    import subprocess
    import sys

    code = "import cartpend; cartpend.sb3.make_vec_env; cartpend.policies.load; cartpend.evaluate.Protocol"
    subprocess.run([sys.executable, "-c", code], check=True)
