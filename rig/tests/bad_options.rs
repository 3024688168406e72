//! Every option that bounds or times something refuses NaN, infinities and
//! out-of-range values with the field and the range in the message (a NaN
//! bound switches its stop off); and the deployment takes the profile's
//! nominal model and soft limit.

mod common;

use std::process::Command;

use env_core::Profile;
use rig::HostConfig;
use rig::Policy;
use rig::VirtualRigConfig;

const BIN: &str = env!("CARGO_BIN_EXE_cartpend-rig");

fn err_of(args: &[&str]) -> String {
    let out = Command::new(BIN).args(args).output().unwrap();
    assert!(!out.status.success(), "{args:?} was accepted");
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    text
}

#[test]
fn deploy_options_name_the_field_and_range() {
    let dep = |extra: &[&str]| {
        let mut a = vec!["deploy", "--rig", "sim://", "--log", "/dev/null", "--status-every", "0"];
        a.extend_from_slice(extra);
        err_of(&a)
    };
    assert!(dep(&["--angle-range", "nan"]).contains("--angle-range: must be a finite number in (0, 3.14"));
    assert!(dep(&["--seconds", "nan"]).contains("seconds: must be a finite number in (0,"));
    assert!(dep(&["--seconds", "inf"]).contains("seconds: must be"));
    assert!(dep(&["--sensor-timeout-periods", "0"]).contains("sensor_timeout_periods: must be in [1,"));
    assert!(dep(&["--track-sine", "nan,1.5"]).contains("--track-sine amplitude: must be a finite number in (0, 0.3] m"));
    assert!(dep(&["--track-sine", "0.15,inf"]).contains("--track-sine period: must be a finite number in [1,"));
    assert!(dep(&["--track-sine", "0.15,0.5"]).contains("--track-sine period: must be"));
    assert!(dep(&["--track-sine", "0.15"]).contains("--track-sine: expected AMPLITUDE_M,PERIOD_S"));
    assert!(dep(&["--track-sine", "0.15,x"]).contains("--track-sine: expected AMPLITUDE_M,PERIOD_S"));
    assert!(dep(&["--track-sine", "0.15,1.5", "--policy", "p.json"]).contains("--track-sine: is for lqr"));
}

#[test]
fn virtual_rig_options_name_the_field_and_range_before_announcing_anything() {
    let vr = |extra: &[&str]| {
        let mut a = vec!["virtual-rig", "--udp", "127.0.0.1:0"];
        a.extend_from_slice(extra);
        let e = err_of(&a);
        assert!(!e.contains("virtual rig on"), "{e}");
        e
    };
    assert!(vr(&["--loss", "2"]).contains("loss (loss_probability): must be a finite number in [0, 1]"));
    assert!(vr(&["--delay", "nan"]).contains("delay (delay_s): must be"));
    assert!(vr(&["--spike-rad", "nan"]).contains("spike_rad: must be"));
    assert!(vr(&["--disconnect-at", "nan"]).contains("disconnect_at (disconnect_at_s): must be"));
    assert!(vr(&["--idle-timeout", "nan"]).contains("idle_timeout (idle_timeout_s): must be"));
    assert!(vr(&["--initial", "100,0,0,0"]).contains("initial x: must be a finite number in [-0.77, 0.77]"));
    assert!(vr(&["--set", "effects.soft_limit.soft_limit_m=50"]).contains("soft_limit_m: must be a finite number in (0, 0.77]"));
}

#[test]
fn host_config_refuses_a_soft_limit_off_the_rail() {
    let m = common::model();
    let mut c = HostConfig::for_model(&m, 10.0);
    assert!(c.validate(&m).is_ok());
    c.soft_limit_m = f64::NAN;
    let e = c.validate(&m).unwrap_err();
    assert!(matches!(&e, rig::Error::Config { field, .. } if field == "soft_limit_m"), "{e:?}");
    assert!(e.to_string().starts_with("soft_limit_m: must be a finite number in (0, 0.5]"), "{e}");
    for v in [50.0, 0.0] {
        let mut p = Profile::report_rig();
        p.set("effects.soft_limit.soft_limit_m", v).unwrap();
        if let Ok(m) = env_core::Model::from_profile(&p) {
            let e = HostConfig::for_model(&m, 10.0).validate(&m).unwrap_err().to_string();
            assert!(e.contains("soft_limit_m") && e.contains("0.77"), "{e}");
        }
    }
    let e = rig::RigMachine::new(VirtualRigConfig::new({
        let mut p = Profile::report_rig();
        p.set("effects.soft_limit.soft_limit_m", 50.0).unwrap();
        p
    }))
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("soft_limit_m"), "{e}");
}

#[test]
fn deploy_takes_the_profiles_soft_limit_and_nominal_model() {
    let mut p = Profile::report_rig();
    p.set("effects.soft_limit.soft_limit_m", 0.3).unwrap();
    let m = rig::rig_model(&p).unwrap();
    let opts = rig::DeployOptions::new("sim://", 5.0, "/dev/null".into());
    assert_eq!(rig::host_config(&opts, &m).soft_limit_m, 0.3);
    // The nominal model: the same as the profile compiled, whatever its randomize table draws.
    assert_eq!(m, env_core::Model::from_profile(&p).unwrap());
    // Deadline and wake offset follow the period.
    let mut p10 = Profile::report_rig();
    p10.set("rig.control_period_s", 0.01).unwrap();
    let m10 = rig::rig_model(&p10).unwrap();
    let c = HostConfig::new(1.0);
    assert_eq!((c.deadline_s(&m10), c.wake_offset_s(&m10)), (0.005, 0.002));
}

struct Late;
impl Policy for Late {
    fn act(&mut self, _: &[f64; 4]) -> f64 {
        1.0
    }
    fn act_at(&mut self, _: &[f64; 4], t_s: f64) -> f64 {
        t_s
    }
    fn answer_was_late(&self) -> bool {
        true
    }
    fn name(&self) -> String {
        "late".into()
    }
    fn operating_range_rad(&self) -> f64 {
        0.5
    }
}

#[test]
fn a_range_override_forwards_the_time_and_lateness() {
    let mut p = rig::WithRange { inner: Box::new(Late), range_rad: 0.2 };
    assert_eq!(p.act_at(&[0.0; 4], 7.0), 7.0);
    assert!(p.answer_was_late());
    assert_eq!(p.operating_range_rad(), 0.2);
}

#[test]
fn voltage_start_up_needs_its_probe_in_volts() {
    let mut p = Profile::report_rig();
    p.actuation = env_core::Actuation::Voltage;
    let m = env_core::Model::from_profile(&p).unwrap();
    let cfg = rig::StartupConfig { homing: rig::Homing::Configured, ..Default::default() };
    let e = rig::Startup::new(&m, cfg.clone()).err().unwrap();
    assert!(matches!(&e, rig::Error::Config { field, .. } if field == "probe_voltage_v"), "{e:?}");
    assert!(e.to_string().starts_with("probe_voltage_v:"), "{e}");
    let cfg = rig::StartupConfig { probe_voltage_v: Some(3.3), ..cfg };
    assert!(rig::Startup::new(&m, cfg).is_ok());
}

#[test]
fn a_failing_start_up_leaves_the_motor_disabled() {
    // A rig whose ADC is railed fails the sensor check at its first frame.
    let mut spec = rig::SimSpec::new();
    spec.rig.scenario = env_core::Scenario { initial: env_core::InitialState::fixed([0.0, 0.0, 3.14159, 0.0]), kicks: vec![] };
    let mut sim = rig::Sim::start(&spec).unwrap();
    let m = common::model();
    let cfg = rig::StartupConfig { timeout_check_s: 0.0, ..Default::default() };
    let stop = std::sync::atomic::AtomicBool::new(false);
    let e = rig::run_startup(&mut sim.host_link, &m, cfg, &stop, &mut |_| {}).unwrap_err();
    assert!(matches!(e, rig::StartupError::Timeout { .. }), "{e}");
    sim.run_rig_for(0.02);
    let ep = sim.rig_episodes().into_iter().next().unwrap();
    // The host's last three frames were the stop: the rig latched a disabled zero.
    assert_eq!(*ep.latched_command.last().unwrap(), 0.0);
    assert!(ep.commands_received >= 3);
}

#[test]
fn every_float_option_refuses_nan_and_inf_and_the_integers_their_bounds() {
    // Issue 34: --max-misses 4000000000 turned that stop off, --episodes 0
    // served one episode, --encoder-offset 5e9 wrapped the i32 wire field
    // (the host read x = -1.4e6 m), baud=0 was accepted.
    let dep_at = |rig: &str, extra: &[&str]| {
        let mut a = vec!["deploy", "--rig", rig, "--log", "/dev/null"];
        a.extend_from_slice(extra);
        err_of(&a)
    };
    let dep = |extra: &[&str]| dep_at("sim://", extra);
    for v in ["nan", "inf", "-inf"] {
        for (opt, field) in [("--seconds", "seconds: must be"), ("--angle-range", "--angle-range: must be"), ("--status-every", "status_interval_s: must be")] {
            let e = dep(&[&format!("{opt}={v}")]);
            assert!(e.contains(field), "{opt}={v}: {e}");
        }
    }
    for v in ["100001", "4000000000"] {
        let e = dep(&["--max-misses", v]);
        assert!(e.contains("max_misses (max_consecutive_misses): must be in [0, 100000]"), "--max-misses {v}: {e}");
    }
    let e = dep(&["--encoder-zero=5000000000"]);
    assert!(e.contains("encoder_zero (calibration.encoder_zero_counts): must be in [-2147483648, 2147483647] counts"), "{e}");
    for b in ["0", "-1", "x"] {
        let e = dep_at(&format!("serial:///dev/ttyACM0?baud={b}"), &[]);
        assert!(e.contains("baud: must be in [1, 12000000]"), "baud={b}: {e}");
    }
    let vr = |extra: &[&str]| {
        let mut a = vec!["virtual-rig", "--udp", "127.0.0.1:0", "--unsigned"];
        a.extend_from_slice(extra);
        let e = err_of(&a);
        assert!(!e.contains("virtual rig on"), "{e}");
        e
    };
    assert!(vr(&["--episodes", "0"]).contains("episodes (max_episodes): must be in [1,"));
    for v in ["5000000000", "-5000000000"] {
        let e = vr(&[&format!("--encoder-offset={v}")]);
        assert!(e.contains("encoder_offset (encoder_offset_counts): must be in [-1000000000, 1000000000] counts"), "{v}: {e}");
    }
    let floats = [
        ("--loss", "loss (loss_probability)"),
        ("--delay", "delay (delay_s)"),
        ("--jitter", "jitter (jitter_s)"),
        ("--spike-at", "spike_at (spike_at_s)"),
        ("--spike-rad", "spike_rad"),
        ("--disconnect-at", "disconnect_at (disconnect_at_s)"),
        ("--silence-at", "silence_at (silence_at_s)"),
        ("--malformed-at", "malformed_at (malformed_at_s)"),
        ("--lift-at", "lift_at (lift_at_s)"),
        ("--assist", "--assist"),
        ("--idle-timeout", "idle_timeout (idle_timeout_s)"),
    ];
    for v in ["nan", "inf", "-inf"] {
        for (opt, field) in floats {
            let e = vr(&[&format!("{opt}={v}")]);
            assert!(e.contains(&format!("{field}: must be")), "{opt}={v}: {e}");
        }
        let e = vr(&[&format!("--initial={v},0,0,0")]);
        assert!(e.contains("initial") && e.contains("x_m: must be"), "--initial {v}: {e}");
    }
    // The simulated rig's spec is held to the same bounds.
    let log = common::temp_path("encoder-offset.log");
    let e = err_of(&["deploy", "--rig", "sim://?encoder_offset=5000000000", "--seconds", "1", "--status-every", "0", "--log", log.to_str().unwrap()]);
    assert!(e.contains("encoder_offset (encoder_offset_counts): must be in"), "{e}");
}

#[test]
fn the_virtual_rig_refuses_a_later_episodes_draw_off_the_rail() {
    // A soft limit drawn in [0.3, 0.95] m, on a 0.77 m half-rail: some
    // episodes' rigs are ones no deployment takes. Before, only the first
    // episode's draw was checked, and the others were served.
    let mut p = Profile::report_rig();
    p.set_randomize("effects.soft_limit.soft_limit_m", 0.3, 0.95).unwrap();
    let first_ok = |seed: u64| {
        let c = VirtualRigConfig { seed, ..VirtualRigConfig::new(p.clone()) };
        let b = env_core::Batch::new(c.profile.clone(), c.scenario.clone(), 1, seed).unwrap();
        b.slot(0).model.soft_limit_m <= b.slot(0).model.rail_half_length_m
    };
    let seed = (0..100).find(|&s| first_ok(s)).unwrap();
    let mut c = VirtualRigConfig::new(p.clone());
    c.seed = seed;
    let e = rig::RigMachine::new(c.clone()).err().expect("a draw off the rail was served").to_string();
    assert!(e.contains("soft_limit_m") && e.contains("draw of the profile's [randomize] table"), "{e}");
    // Serving one episode, only its (good) draw matters.
    c.max_episodes = Some(1);
    assert!(rig::RigMachine::new(c).is_ok());
    // A range inside the rail is served.
    let mut inside = Profile::report_rig();
    inside.set_randomize("effects.soft_limit.soft_limit_m", 0.3, 0.5).unwrap();
    assert!(rig::RigMachine::new(VirtualRigConfig::new(inside)).is_ok());
}
