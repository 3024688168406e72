"""Issue 35, item 4: `cartpend log export LOG --mcap OUT.mcap`, the rig run as Foxglove opens it.

The MCAP file is read back with Foxglove's own `mcap` Python package, and every record
is checked against the log as this file reads it itself (its own parser of the log's
bytes, with zlib's CRC-32, not the Rust reader the export uses).
"""

from __future__ import annotations

import json
import struct
import zlib
from pathlib import Path

import pytest
from mcap.reader import make_reader

from cartpend.cli import main as cli_main

# The record: cycle, t_s, flags, fault, status, sensor_seq, rig_time_us, encoder, adc,
# amp_readback, latched_set_point, latched_command_seq, obs[4], command, set_point,
# command_seq, period_error_us, compute_us, frame_age_us; zero padding; CRC-32.
RECORD = struct.Struct("<QdBBHIQiiiiI4ddiIfff")
RECORD_LEN = 120
FRESH, CYCLE, MISSED, STOP = 1, 2, 4, 8


def read_log(path: Path) -> tuple[dict[str, str], list[dict]]:
    """The log's metadata and records, parsed from its bytes (docs: rig/src/log/file.rs)."""
    b = path.read_bytes()
    assert b[:8] == b"CPRIGLG1"
    rec_len, meta_len = struct.unpack_from("<II", b, 8)
    assert rec_len == RECORD_LEN
    text = b[16:16 + meta_len]
    assert struct.unpack_from("<I", b, 16 + meta_len)[0] == zlib.crc32(text)
    meta = dict(line.split("=", 1) for line in text.decode().splitlines() if "=" in line)
    body = b[20 + meta_len:]
    records = []
    for i in range(len(body) // RECORD_LEN):
        chunk = body[i * RECORD_LEN:(i + 1) * RECORD_LEN]
        assert struct.unpack_from("<I", chunk, RECORD_LEN - 4)[0] == zlib.crc32(chunk[:RECORD_LEN - 4])
        v = RECORD.unpack_from(chunk)
        records.append(dict(
            cycle=v[0], t_s=v[1], flags=v[2], fault=v[3], status=v[4], sensor_seq=v[5], rig_time_us=v[6],
            encoder_counts=v[7], adc_code=v[8], amp_readback_code=v[9], latched_set_point_code=v[10],
            latched_command_seq=v[11], obs=v[12:16], command=v[16], set_point_code=v[17], command_seq=v[18],
            period_error_us=v[19], compute_us=v[20], frame_age_us=v[21]))
    return meta, records


def f32(v) -> float:
    """`v` as the f32 the log holds (the export writes an f32's shortest decimal)."""
    return struct.unpack("<f", struct.pack("<f", v))[0]


def read_mcap(path: Path):
    """Messages per topic as (log_time, sequence, decoded JSON), the schemas, the metadata."""
    by_topic: dict[str, list] = {}
    schemas: dict[str, tuple[str, str, dict]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
            schemas[channel.topic] = (schema.name, schema.encoding, json.loads(schema.data))
            by_topic.setdefault(channel.topic, []).append((message.log_time, message.sequence, json.loads(message.data)))
        f.seek(0)
        metadata = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    return by_topic, schemas, metadata


def conforms(value: dict, schema: dict) -> None:
    """`value` has every field its JSON schema requires, of its type (what Foxglove's panels read)."""
    types = {"number": (int, float), "integer": (int,), "boolean": (bool,), "string": (str,), "object": (dict,)}
    assert set(value) == set(schema["properties"]), (sorted(value), sorted(schema["properties"]))
    for name in schema["required"]:
        allowed = schema["properties"][name]["type"]
        allowed = allowed if isinstance(allowed, list) else [allowed]
        ok = any(t == "null" and value[name] is None or t != "null" and isinstance(value[name], types[t])
                 and not (t in ("integer", "number") and isinstance(value[name], bool)) for t in allowed)
        assert ok, (name, value[name], allowed)


@pytest.fixture(scope="module")
def lossy_run(tmp_path_factory):
    """A 3 s LQR run on the virtual rig in virtual time, losing 3 % of the frames (so
    that drained frames, lost samples and their events are in the log), and its export."""
    d = tmp_path_factory.mktemp("mcap")
    log, out = d / "run.log", d / "run.mcap"
    rig = "sim://?initial=0,0,0.05,0&loss=0.03&seed=5"
    assert cli_main(["deploy", "--rig", rig, "--seconds", "3", "--log", str(log), "--status-every", "0",
                     "--sensor-timeout-periods", "100", "--max-misses", "100000"]) == 0
    assert cli_main(["log", "export", str(log), "--mcap", str(out)]) == 0
    return log, out


def test_every_record_of_the_log_is_a_message_of_its_channel(lossy_run):
    log, out = lossy_run
    meta, records = read_log(log)
    by_topic, schemas, metadata = read_mcap(out)
    assert set(by_topic) == {"/rig/reading", "/rig/latched_command", "/host/command", "/events", "/run/meta"}
    fresh = [r for r in records if r["flags"] & FRESH]
    cycles = [r for r in records if r["flags"] & CYCLE]
    assert len(fresh) > 500 and len(cycles) > 500 and len(fresh) + len(cycles) > len(records)
    t0 = fresh[0]["rig_time_us"]
    readings, latched, commands = by_topic["/rig/reading"], by_topic["/rig/latched_command"], by_topic["/host/command"]
    assert len(readings) == len(latched) == len(fresh) and len(commands) == len(cycles)
    per_code = float(meta["amp_units_per_code"])
    for r, (t, seq, m), (t2, seq2, lm) in zip(fresh, readings, latched):
        assert t == t2 == round(r["t_s"] * 1e9) and seq == seq2 == r["sensor_seq"]
        assert m["sensor_seq"] == r["sensor_seq"] and m["acted"] == bool(r["flags"] & CYCLE)
        assert [m["x_m"], m["x_dot_m_s"], m["theta_rad"], m["theta_dot_rad_s"]] == list(r["obs"])
        for k in ("encoder_counts", "adc_code", "amp_readback_code", "status", "fault"):
            assert m[k] == r[k], k
        assert m["frame_age_us"] == f32(r["frame_age_us"])
        assert m["rig_time_s"] == pytest.approx((r["rig_time_us"] - t0) * 1e-6, abs=1e-12)
        assert lm["latched_command_a"] == r["latched_set_point_code"] * per_code
        assert lm["latched_set_point_code"] == r["latched_set_point_code"]
        assert lm["latched_command_seq"] == r["latched_command_seq"] and lm["motor_enabled"] == bool(r["status"] & 1)
        conforms(m, schemas["/rig/reading"][2])
        conforms(lm, schemas["/rig/latched_command"][2])
    for r, (t, seq, m) in zip(cycles, commands):
        assert t == round(r["t_s"] * 1e9) and m["cycle"] == r["cycle"] and m["host_time_s"] == r["t_s"]
        assert m["command_a"] == r["command"] and m["set_point_code"] == r["set_point_code"]
        assert m["command_seq"] == r["command_seq"]
        assert m["period_error_us"] == f32(r["period_error_us"]) and m["compute_us"] == f32(r["compute_us"])
        assert m["deadline_missed"] == bool(r["flags"] & MISSED) and m["stop"] == bool(r["flags"] & STOP)
        conforms(m, schemas["/host/command"][2])
    # The run's metadata: the log's header, as a metadata record and on /run/meta.
    run = metadata["cartpend.run"]
    assert {k: run[k] for k in meta} == meta and run["log.records"] == str(len(records))
    [(_, _, rm)] = by_topic["/run/meta"]
    assert rm["meta"] == run and rm["records"] == len(records) and rm["corrupt_records"] == 0
    # Log time orders a run: each channel's messages come in time order.
    for topic, msgs in by_topic.items():
        assert all(a[0] <= b[0] for a, b in zip(msgs, msgs[1:])), topic


def test_the_events_are_foxglove_log_messages_of_the_stop_and_the_lost_frames(lossy_run):
    log, out = lossy_run
    _, records = read_log(log)
    by_topic, schemas, _ = read_mcap(out)
    name, _, schema = schemas["/events"]
    assert name == "foxglove.Log"
    events = [m for _, _, m in by_topic["/events"]]
    for e in events:
        assert set(e) == set(schema["required"]) and e["level"] in (1, 2, 3, 4, 5)
    text = [e["message"] for e in events]
    assert sum("stop at cycle" in t for t in text) == 1
    stop = next(r for r in records if r["flags"] & STOP)
    assert f"stop at cycle {stop['cycle']}" in " ".join(text)
    # Every gap in the sensor sequence numbers is one "lost" event, naming how many.
    seqs = sorted({r["sensor_seq"] for r in records if r["flags"] & FRESH})
    gaps = [(a, b) for a, b in zip(seqs, seqs[1:]) if b - a > 1]
    lost = [t for t in text if "sensor frame(s) lost" in t]
    assert gaps and len(lost) == len(gaps)
    assert all(t.startswith(f"{b - a - 1} sensor frame(s) lost (seq {a + 1} to {b - 1})") for t, (a, b) in zip(lost, gaps))
    assert "motor enabled" in text
    assert not any("without a stop record" in t for t in text)


def test_numeric_fields_are_plottable_in_the_schemas(lossy_run):
    _, out = lossy_run
    _, schemas, _ = read_mcap(out)
    reading = schemas["/rig/reading"][2]["properties"]
    for k in ("x_m", "x_dot_m_s", "theta_rad", "theta_dot_rad_s"):
        assert "number" in reading[k]["type"] and reading[k]["description"]
    assert "number" in schemas["/host/command"][2]["properties"]["command_a"]["type"]


def test_bad_outputs_and_inputs_are_refused_by_name_and_leave_files_as_they_were(lossy_run, tmp_path, capfd):
    log, _ = lossy_run
    capfd.readouterr()
    # An MCAP path in a missing directory.
    missing = tmp_path / "no" / "such" / "dir" / "run.mcap"
    assert cli_main(["log", "export", str(log), "--mcap", str(missing)]) != 0
    err = capfd.readouterr().err
    assert "--mcap" in err and "does not exist" in err and str(missing.parent) in err, err
    # A log that is not a log: an earlier export of that name stays as it was.
    not_a_log = tmp_path / "notes.txt"
    not_a_log.write_text("t,u,x,theta\n0,0,0,0\n")
    earlier = tmp_path / "earlier.mcap"
    earlier.write_bytes(b"an earlier export")
    assert cli_main(["log", "export", str(not_a_log), "--mcap", str(earlier)]) != 0
    err = capfd.readouterr().err
    assert "not a cartpend rig log" in err and str(not_a_log) in err, err
    assert earlier.read_bytes() == b"an earlier export"
    assert set(tmp_path.iterdir()) == {not_a_log, earlier}, list(tmp_path.iterdir())  # no temporary left
    # The output is the log itself: refused, the log intact.
    before = log.read_bytes()
    assert cli_main(["log", "export", str(log), "--mcap", str(log)]) != 0
    err = capfd.readouterr().err
    assert "--mcap" in err and "would destroy it" in err, err
    assert log.read_bytes() == before
    # Neither --csv nor --mcap: says what to give.
    assert cli_main(["log", "export", str(log)]) != 0
    err = capfd.readouterr().err
    assert "--csv" in err and "--mcap" in err, err


def test_the_virtual_rigs_true_states_join_the_readings_by_sequence_number(tmp_path):
    """`virtual-rig --truth FILE` writes the simulator's state at every tick; the export puts
    each beside the reading the rig sent at that tick. The join is by sequence number: the
    readings (encoder, potentiometer) match the true state at their own tick better than at
    the tick before or after (the cart moves about a millimetre a tick here)."""
    import csv

    from conftest import serve_virtual_rig

    log, truth, out = tmp_path / "run.log", tmp_path / "truth.csv", tmp_path / "run.mcap"
    with serve_virtual_rig("--truth", str(truth)) as url:
        assert cli_main(["deploy", "--rig", url, "--seconds", "2", "--log", str(log), "--status-every", "0",
                         "--sensor-timeout-periods", "100", "--max-misses", "100000"]) == 0
    rows = list(csv.DictReader(open(truth)))
    assert rows and {r["episode"] for r in rows} == {"0"}
    assert cli_main(["log", "export", str(log), "--mcap", str(out), "--truth", str(truth)]) == 0
    by_topic, schemas, _ = read_mcap(out)
    true, readings = by_topic["/sim/true_state"], {seq: m for _, seq, m in by_topic["/rig/reading"]}
    assert len(true) == len(readings) > 300
    for _, seq, m in true:
        conforms(m, schemas["/sim/true_state"][2])
        assert m["tick"] == seq - 1 and seq in readings
    state = {int(r["tick"]) + 1: float(r["x_m"]) for r in rows}
    def misfit(shift: int) -> float:
        return sum((readings[s]["x_m"] - state[s + shift]) ** 2 for s in readings if s + shift in state and s > 2)
    assert misfit(0) < misfit(-1) and misfit(0) < misfit(1), (misfit(-1), misfit(0), misfit(1))
    # A truth file that is not one is refused by name.
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    assert cli_main(["log", "export", str(log), "--mcap", str(tmp_path / "x.mcap"), "--truth", str(bad)]) != 0
