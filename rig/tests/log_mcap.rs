//! A run log as MCAP (issue 35): every record on its channel, the events a
//! rig operator looks for, the true states where the virtual rig gave them,
//! read back with the `mcap` crate's own reader. (The Python test
//! tests/test_log_mcap.py reads a real run's export with Foxglove's Python
//! package against its own parser of the log.)

use std::collections::BTreeMap;
use std::io::Cursor;

use rig::{flags, parse_log, status, write_mcap, LogContents, Meta, Record, TruthRow};
use serde_json::Value;

const PER_CODE: f64 = 12.0 / 32767.0;

fn meta() -> Meta {
    let mut m = Meta::new();
    m.insert("amp_units_per_code".into(), PER_CODE.to_string());
    m.insert("actuation".into(), "current".into());
    m.insert("policy".into(), "lqr".into());
    m
}

/// 40 cycles: sample 11 lost, sample 21 drained beside 22 in one cycle,
/// deadlines missed at cycles 30-32, the watchdog bit from cycle 35, the stop last.
fn records() -> Vec<Record> {
    let mut out = Vec::new();
    let mut seq = 0u32;
    for c in 0..40u64 {
        seq += if c == 11 { 2 } else { 1 };
        let mut st = status::ENABLED;
        if c >= 35 {
            st |= status::WATCHDOG;
        }
        let base = Record {
            cycle: c,
            t_s: c as f64 * 0.005,
            flags: flags::FRESH | flags::CYCLE,
            sensor_seq: seq,
            rig_time_us: seq as u64 * 5000,
            encoder_counts: c as i32 * 3 - 7,
            adc_code: 2048 + c as i32,
            latched_set_point_code: 100 * c as i32,
            latched_command_seq: c as u32,
            status: st,
            obs: [0.001 * c as f64, -0.5, 0.01 * c as f64, 0.25],
            command: 0.125 * c as f64,
            set_point_code: 341 * c as i32,
            command_seq: c as u32 + 1,
            period_error_us: 3.5,
            compute_us: 20.25,
            frame_age_us: 100.0,
            ..Default::default()
        };
        if c == 20 {
            // an older frame drained in the same cycle: logged, not acted on
            out.push(Record { flags: flags::FRESH, ..base });
            seq += 1;
            out.push(Record { sensor_seq: seq, rig_time_us: seq as u64 * 5000, ..base });
            continue;
        }
        let mut r = base;
        if (30..33).contains(&c) {
            r.flags |= flags::MISSED;
        }
        if c == 39 {
            r.flags |= flags::STOP;
            r.command = 0.0;
        }
        out.push(r);
    }
    out
}

fn log_of(records: Vec<Record>) -> LogContents {
    parse_log(&rig::encode_log(&meta(), &records)).unwrap()
}

/// topic -> [(log_time, sequence, JSON)], and topic -> (schema name, schema JSON).
type Read = (BTreeMap<String, Vec<(u64, u32, Value)>>, BTreeMap<String, (String, Value)>);

fn read(bytes: &[u8]) -> Read {
    let mut msgs: BTreeMap<String, Vec<(u64, u32, Value)>> = BTreeMap::new();
    let mut schemas = BTreeMap::new();
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        assert_eq!(m.channel.message_encoding, "json");
        let s = m.channel.schema.as_ref().expect("every channel has a schema");
        assert_eq!(s.encoding, "jsonschema");
        schemas.insert(m.channel.topic.clone(), (s.name.clone(), serde_json::from_slice(&s.data).unwrap()));
        msgs.entry(m.channel.topic.clone()).or_default().push((m.log_time, m.sequence, serde_json::from_slice(&m.data).unwrap()));
    }
    (msgs, schemas)
}

fn export(log: &LogContents, truth: Option<&[TruthRow]>) -> Vec<u8> {
    let mut c = Cursor::new(Vec::new());
    write_mcap(&mut c, log, truth).unwrap();
    c.into_inner()
}

/// Equal to the last bit or so: serde_json (without its `float_roundtrip`
/// feature) may read a float back one ULP off what it wrote; the Python test
/// reads the same file back exactly.
fn close(a: f64, b: f64) {
    assert!((a - b).abs() <= 1e-15 * b.abs().max(1.0), "{a} != {b}");
}

fn events(msgs: &BTreeMap<String, Vec<(u64, u32, Value)>>) -> Vec<String> {
    msgs["/events"].iter().map(|(_, _, v)| v["message"].as_str().unwrap().to_string()).collect()
}

#[test]
fn every_record_is_a_message_on_its_channel() {
    let log = log_of(records());
    let (msgs, schemas) = read(&export(&log, None));
    let fresh: Vec<&Record> = log.records.iter().filter(|r| r.has(flags::FRESH)).collect();
    let cycles: Vec<&Record> = log.records.iter().filter(|r| r.has(flags::CYCLE)).collect();
    assert_eq!((fresh.len(), cycles.len()), (41, 40));
    assert_eq!(msgs["/rig/reading"].len(), 41);
    assert_eq!(msgs["/rig/latched_command"].len(), 41);
    assert_eq!(msgs["/host/command"].len(), 40);
    for (r, (t, seq, v)) in fresh.iter().zip(&msgs["/rig/reading"]) {
        assert_eq!((*t, *seq), ((r.t_s * 1e9).round() as u64, r.sensor_seq));
        close(v["theta_rad"].as_f64().unwrap(), r.obs[2]);
        assert_eq!(v["encoder_counts"].as_i64().unwrap(), r.encoder_counts as i64);
        assert_eq!(v["acted"].as_bool().unwrap(), r.has(flags::CYCLE));
        assert!((v["rig_time_s"].as_f64().unwrap() - (r.rig_time_us - 5000) as f64 * 1e-6).abs() < 1e-12);
    }
    for (r, (_, _, v)) in fresh.iter().zip(&msgs["/rig/latched_command"]) {
        close(v["latched_command_a"].as_f64().unwrap(), r.latched_set_point_code as f64 * PER_CODE);
    }
    for (r, (_, seq, v)) in cycles.iter().zip(&msgs["/host/command"]) {
        assert_eq!(*seq as u64, r.cycle);
        close(v["command_a"].as_f64().unwrap(), r.command);
        assert_eq!(v["stop"].as_bool().unwrap(), r.has(flags::STOP));
        assert_eq!(v["deadline_missed"].as_bool().unwrap(), r.has(flags::MISSED));
    }
    // Every message has exactly its schema's fields, all required.
    for (topic, list) in &msgs {
        let (_, schema) = &schemas[topic];
        let props: Vec<&String> = schema["properties"].as_object().unwrap().keys().collect();
        for (_, _, v) in list {
            let mut keys: Vec<&String> = v.as_object().unwrap().keys().collect();
            keys.sort();
            let mut want = props.clone();
            want.sort();
            assert_eq!(keys, want, "{topic}");
        }
    }
    assert_eq!(schemas["/events"].0, "foxglove.Log");
}

#[test]
fn the_events_name_the_lost_frame_the_missed_deadlines_the_watchdog_and_the_stop() {
    let (msgs, _) = read(&export(&log_of(records()), None));
    let ev = events(&msgs);
    let has = |s: &str| ev.iter().filter(|e| e.contains(s)).count();
    assert_eq!(has("1 sensor frame(s) lost (seq 12 to 12)"), 1, "{ev:?}");
    assert_eq!(has("3 deadline(s) missed from cycle 30"), 1, "{ev:?}");
    assert_eq!(has("rig watchdog fired"), 1, "{ev:?}");
    assert_eq!(has("stop at cycle 39"), 1, "{ev:?}");
    assert_eq!(has("motor enabled"), 1, "{ev:?}");
    assert_eq!(has("without a stop record"), 0, "{ev:?}");
    let times: Vec<u64> = msgs["/events"].iter().map(|m| m.0).collect();
    assert!(times.windows(2).all(|w| w[0] <= w[1]), "{times:?}");
}

#[test]
fn a_log_cut_short_or_damaged_says_so() {
    let mut recs = records();
    recs.truncate(25);
    let mut bytes = rig::encode_log(&meta(), &recs);
    let n = bytes.len();
    bytes[n - 3 * rig::RECORD_LEN + 9] ^= 0xFF; // one damaged record
    bytes.extend_from_slice(&[0u8; 17]); // a torn tail
    let log = parse_log(&bytes).unwrap();
    let (msgs, _) = read(&export(&log, None));
    let ev = events(&msgs);
    assert!(ev.iter().any(|e| e.contains("ends without a stop record")), "{ev:?}");
    assert!(ev.iter().any(|e| e.contains("1 corrupt record(s) (skipped) and 17 torn byte(s)")), "{ev:?}");
    let meta = &msgs["/run/meta"][0].2;
    assert_eq!((meta["corrupt_records"].as_u64(), meta["torn_bytes"].as_u64()), (Some(1), Some(17)));
}

#[test]
fn true_states_join_the_readings_by_sequence_number() {
    let log = log_of(records());
    // The virtual rig's tick k sent sample k + 1; ticks 0..=50 (more than the log holds).
    let truth: Vec<TruthRow> = (0..=50u64)
        .map(|k| TruthRow { episode: 0, tick: k, rig_time_s: k as f64 * 0.005, state: [k as f64, 0.0, -(k as f64), 1.0], latched_command: 0.5, latched_seq: 0 })
        .collect();
    let (msgs, _) = read(&export(&log, Some(&truth)));
    let t = &msgs["/sim/true_state"];
    assert_eq!(t.len(), 41, "one per reading received");
    for ((_, seq, v), (_, rseq, _)) in t.iter().zip(&msgs["/rig/reading"]) {
        assert_eq!(seq, rseq);
        assert_eq!(v["tick"].as_u64().unwrap() + 1, *seq as u64);
        close(v["x_m"].as_f64().unwrap(), (*seq - 1) as f64);
    }
    // Without truth, no such channel.
    assert!(!read(&export(&log, None)).0.contains_key("/sim/true_state"));
}

#[test]
fn a_nan_reading_is_null_not_a_broken_file() {
    let mut recs = records();
    recs[3].obs[1] = f64::NAN;
    let (msgs, schemas) = read(&export(&log_of(recs), None));
    assert!(msgs["/rig/reading"][3].2["x_dot_m_s"].is_null());
    assert_eq!(schemas["/rig/reading"].1["properties"]["x_dot_m_s"]["type"], serde_json::json!(["number", "null"]));
}

#[test]
fn a_log_without_its_drive_is_refused_by_name() {
    let mut m = meta();
    m.remove("actuation");
    let log = parse_log(&rig::encode_log(&m, &records())).unwrap();
    let e = write_mcap(Cursor::new(Vec::new()), &log, None).unwrap_err().to_string();
    assert!(e.contains("actuation"), "{e}");
}

#[test]
fn export_refuses_a_missing_directory_and_the_input_and_keeps_an_earlier_file() {
    let dir = std::env::temp_dir().join(format!("cartpend-mcap-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log_path = dir.join("run.log");
    std::fs::write(&log_path, rig::encode_log(&meta(), &records())).unwrap();
    let log = rig::read_log(&log_path).unwrap();
    let e = rig::export_mcap(&log, &log_path, None, &dir.join("nope/run.mcap")).unwrap_err().to_string();
    assert!(e.contains("--mcap") && e.contains("does not exist"), "{e}");
    let e = rig::export_mcap(&log, &log_path, None, &log_path).unwrap_err().to_string();
    assert!(e.contains("would destroy it"), "{e}");
    // A failed export (a log the export refuses) leaves an earlier file as it was, and no temporary.
    let out = dir.join("run.mcap");
    std::fs::write(&out, b"earlier").unwrap();
    let mut bad = log.clone();
    bad.meta.remove("amp_units_per_code");
    assert!(rig::export_mcap(&bad, &log_path, None, &out).is_err());
    assert_eq!(std::fs::read(&out).unwrap(), b"earlier");
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 2);
    // And a good one replaces it whole.
    let s = rig::export_mcap(&log, &log_path, None, &out).unwrap();
    assert_eq!(s.total(), read(&std::fs::read(&out).unwrap()).0.values().map(|v| v.len() as u64).sum::<u64>());
    std::fs::remove_dir_all(&dir).ok();
}
