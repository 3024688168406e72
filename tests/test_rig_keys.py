"""The rig's authenticated session from Python and the command line (issue 34,
part 1): the key options reach `cartpend-rig`, a key file others may read is
refused, a host with another key gets the rig's word for it, and both sides
say how the link is secured. The protocol itself is tested in Rust
(rig/tests/session_auth.rs, and the attacker of rig/tests/sim_harness.rs)."""

import os
import socket
import subprocess
import sys

import pytest

import cartpend
from cartpend.cli._forward import find_tool

RIG = find_tool("cartpend-rig")


def keygen(path) -> None:
    subprocess.run([RIG, "keygen", "--out", str(path)], check=True, capture_output=True)


def test_every_rig_command_takes_key_and_unsigned():
    for argv in ([RIG, "deploy", "--help"], [RIG, "virtual-rig", "--help"], [sys.executable, "-m", "cartpend", "deploy", "--help"]):
        out = subprocess.run(argv, capture_output=True, text=True).stdout
        assert "--key" in out and "--unsigned" in out, argv
    out = subprocess.run([RIG, "keygen", "--help"], capture_output=True, text=True).stdout
    assert "0600" in out


def test_a_key_file_others_may_read_is_refused_with_the_fix(tmp_path):
    key = tmp_path / "rig.key"
    keygen(key)
    assert os.stat(key).st_mode & 0o777 == 0o600
    os.chmod(key, 0o644)
    with pytest.raises(ValueError, match="chmod 600"):
        cartpend.RigEnv("udp://127.0.0.1:9", "balance", log_dir=str(tmp_path), key=str(key), verbose=False)
    with pytest.raises(ValueError, match="conflicts with --key"):
        cartpend.RigEnv("udp://127.0.0.1:9", "balance", log_dir=str(tmp_path), key=str(key), unsigned=True, verbose=False)


def test_rig_env_says_how_its_link_is_secured(tmp_path, capsys):
    env = cartpend.RigEnv("udp://127.0.0.1:9", "balance", log_dir=str(tmp_path), unsigned=True)
    assert "UNSIGNED" in capsys.readouterr().out
    env.close()
    env = cartpend.RigEnv("sim://?initial=0,0,0.05,0", "balance", log_dir=str(tmp_path))
    assert "signed (HMAC-SHA256" in capsys.readouterr().out
    env.close()


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_host_with_another_key_is_told_and_an_unsigned_one_refused(tmp_path):
    other = tmp_path / "other.key"
    keygen(other)
    port = _free_port()
    rig = subprocess.Popen([RIG, "virtual-rig", "--udp", f"127.0.0.1:{port}", "--idle-timeout", "600"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        first = rig.stdout.readline()
        assert first.startswith("virtual rig on udp://"), first
        second = rig.stdout.readline()
        assert second.startswith("link: signed (HMAC-SHA256"), second
        deploy = [sys.executable, "-m", "cartpend", "deploy", "--rig", f"udp://127.0.0.1:{port}", "--seconds", "1",
                  "--status-every", "0"]
        r = subprocess.run(deploy + ["--log", str(tmp_path / "a.log"), "--key", str(other)],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode != 0 and "different keys" in r.stderr, r.stderr
        r = subprocess.run(deploy + ["--log", str(tmp_path / "b.log"), "--unsigned"], capture_output=True, text=True, timeout=120)
        assert r.returncode != 0 and "takes signed frames only" in r.stderr, r.stderr
        assert "UNSIGNED" in r.stdout
    finally:
        rig.kill()
        rig.wait()
