//! The start-up state machine: reversed sensors are caught during the sign
//! check; against the virtual rig the whole sequence runs (hanging at rest,
//! centring, re-zero of a potentiometer offset, lifted into range) and hands
//! a calibration to the balancing loop.

mod common;

use std::f64::consts::PI;
use std::sync::atomic::AtomicBool;

use common::*;
use env_core::{EffectId, InitialState, Profile, Scenario};
use rig::StopReason;
use rig::{status, FaultCode, SensorFrame};
use rig::{Homing, Stage, Startup, StartupConfig, StartupError};
use rig::VirtualRigConfig;

fn frame(counts: i32, adc: i32) -> SensorFrame {
    SensorFrame { encoder_counts: counts, adc_angle_code: adc, amp_readback_code: 0, latched_set_point_code: 0, command_seq: 0, status: 0, fault: FaultCode::None }
}

/// Feeds the sign check a cart that moves `dir_counts` per sample and an
/// angle that moves `dir_adc` codes per sample under the +x pulse.
fn sign_check(dir_counts: i32, dir_adc: i32) -> Result<Stage, StartupError> {
    let m = model();
    let mut sm = Startup::new(&m, StartupConfig::default()).unwrap();
    // Hanging: ADC code near +pi.
    let hang = 32000;
    for _ in 0..10 {
        sm.step(&frame(0, hang))?;
    }
    assert_eq!(sm.stage, Stage::CheckSigns);
    let (mut c, mut a) = (0, hang);
    for _ in 0..200 {
        let act = sm.step(&frame(c, a))?;
        if act.command > 0.0 {
            c += dir_counts;
            a += dir_adc;
        }
        if sm.stage != Stage::CheckSigns {
            break;
        }
    }
    Ok(sm.stage)
}

#[test]
fn reversed_encoder_or_potentiometer_is_caught_in_the_sign_check() {
    // The model says: pushing the cart +x swings a hanging pendulum to +theta.
    assert_eq!(sign_check(2, 3).unwrap(), Stage::HomePlus);
    assert!(matches!(sign_check(-2, 3), Err(StartupError::EncoderReversed { .. })));
    assert!(matches!(sign_check(2, -3), Err(StartupError::PotentiometerReversed { .. })));
    assert!(matches!(sign_check(0, 3), Err(StartupError::NoMotion { .. })));
    let e = sign_check(-2, 3).unwrap_err().to_string();
    assert!(e.contains("encoder reversed"), "{e}");
}

/// Homing against a kinematic cart that moves one encoder count per
/// frame the way it is pushed, on a rig whose switches close at
/// `plus_counts` and `minus_counts` and (as on the report's rig) cut the
/// motor beyond them, until `push_back` frames later a person pushes the
/// cart back inside. Returns the stages seen and the result.
fn home(start: i64, plus_counts: i64, minus_counts: i64) -> (Vec<Stage>, Result<i64, StartupError>) {
    let m = model();
    let cfg = StartupConfig { homing: Homing::Switches, timeout_home_s: 60.0, ..Default::default() };
    let mut sm = Startup::new(&m, cfg).unwrap();
    for _ in 0..10 {
        sm.step(&frame(0, 32000)).unwrap();
    }
    // The sign check passes: the angle follows the cart the model's way.
    let (mut c, hang) = (start, 32000);
    let mut stages = vec![sm.stage];
    let mut stranded_frames = 0;
    for _ in 0..200_000 {
        let closed = c >= plus_counts || c <= minus_counts;
        let adc = if sm.stage == Stage::CheckSigns { hang + (c - start) as i32 * 3 } else { hang };
        let mut f = frame(c as i32, adc);
        if closed {
            f.status |= status::SOFT_LIMIT;
        }
        let act = match sm.step(&f) {
            Ok(a) => a,
            Err(e) => return (stages, Err(e)),
        };
        if *stages.last().unwrap() != sm.stage {
            stages.push(sm.stage);
        }
        if sm.stage == Stage::Centre {
            return (stages, Ok(sm.calibration.encoder_zero_counts));
        }
        if closed {
            stranded_frames += 1;
            if stranded_frames > 400 {
                c = if c > 0 { plus_counts - 150 } else { minus_counts + 150 };
                stranded_frames = 0;
            }
        } else if act.enable && act.command != 0.0 {
            c += act.command.signum() as i64;
        }
    }
    panic!("homing did not finish: stage {:?}", sm.stage)
}

#[test]
fn homing_finds_the_zero_midway_between_the_switches() {
    // 1.0 m between the switches is 3058 counts of 0.327 mm; the encoder
    // powered up 1000 counts off centre.
    let (stages, zero) = home(0, 1000 + 1529, 1000 - 1529);
    assert_eq!(stages, [Stage::CheckSigns, Stage::HomePlus, Stage::HomeMinus, Stage::Centre]);
    assert_eq!(zero.unwrap(), 1000);
    // A cart that the sign pulse took beyond the + switch waits to be
    // pushed back before its + edge counts.
    let (stages, zero) = home(1000 + 1509, 1000 + 1529, 1000 - 1529);
    assert_eq!(stages, [Stage::CheckSigns, Stage::HomePlus, Stage::HomeMinus, Stage::Centre]);
    assert_eq!(zero.unwrap(), 1000);
    // A cart beyond a switch from the start cannot be sign-checked.
    let (_, r) = home(1000 + 1600, 1000 + 1529, 1000 - 1529);
    let e = r.unwrap_err();
    assert!(matches!(e, StartupError::BeyondSwitch), "{e:?}");
    assert!(e.to_string().contains("push it back inside"), "{e}");
}

#[test]
fn homing_catches_a_wrong_encoder_scale() {
    // The switches 0.9 m apart by the encoder: the profile's scale is wrong.
    let (_, r) = home(0, 1376, -1376);
    let e = r.unwrap_err();
    assert!(matches!(e, StartupError::HomingSpan { .. }), "{e:?}");
    assert!(e.to_string().contains("encoder_m_per_count"), "{e}");
    // Without switches in the profile, switch homing is refused up front.
    let mut p = Profile::report_rig();
    p.set_on(EffectId::SoftLimit, false);
    let m = env_core::Batch::new(p, Scenario::default(), 1, 0).unwrap().slot(0).model;
    let e = Startup::new(&m, StartupConfig::default()).err().unwrap().to_string();
    assert!(e.contains("soft_limit") && e.contains("configured"), "{e}");
    assert!(Startup::new(&m, StartupConfig { homing: Homing::Configured, ..Default::default() }).is_ok());
}

/// Runs a full start-up (configured zero, swing-up: no wait in range) on
/// a standing cart whose hanging pendulum reads `theta(t_s)`; returns the
/// stages seen and the result (the calibration at `Ready`).
fn rest_and_re_zero(theta: impl Fn(f64) -> f64) -> (Vec<Stage>, Result<f64, StartupError>) {
    let m = model();
    let cfg = StartupConfig { homing: Homing::Configured, in_range_rad: None, timeout_rest_s: 20.0, ..Default::default() };
    let mut sm = Startup::new(&m, cfg).unwrap();
    let (mut c, mut stages, mut t_s) = (0i64, vec![sm.stage], 0.0);
    for _ in 0..20_000 {
        // The sign pulse moves the cart and swings the pendulum the model's way.
        let pulse = if sm.stage == Stage::CheckSigns { 3.0 * c as f64 * 1e-4 } else { 0.0 };
        let adc = m.sensors.angle_to_adc_code(theta(t_s) + pulse);
        let act = match sm.step(&frame(c as i32, adc as i32)) {
            Ok(a) => a,
            Err(e) => return (stages, Err(e)),
        };
        if sm.stage == Stage::CheckSigns && act.command != 0.0 {
            c += act.command.signum() as i64;
        } else {
            t_s += m.period_s;
        }
        if *stages.last().unwrap() != sm.stage {
            stages.push(sm.stage);
        }
        if sm.stage == Stage::Ready {
            return (stages, Ok(sm.calibration.angle_offset_rad));
        }
    }
    panic!("start-up did not finish: stage {:?}", sm.stage)
}

#[test]
fn the_rest_check_waits_out_a_creep_and_the_re_zero_averages_out_a_swing() {
    let period_s = model().body.hanging_period_s();
    let hang_rad = PI - 0.05; // a potentiometer 0.05 rad off
    // A swing of 3 mrad left within the rest band: averaged over whole
    // periods it leaves no bias in the re-zero (one ADC step is 0.1 mrad).
    let swing = |t: f64| hang_rad + 0.003 * (2.0 * PI * t / period_s).sin();
    let (stages, offset) = rest_and_re_zero(swing);
    assert_eq!(stages, [Stage::CheckSensors, Stage::CheckSigns, Stage::Centre, Stage::WaitAtRest, Stage::ReZero, Stage::Ready]);
    let offset = offset.unwrap();
    assert!((offset - -0.05).abs() < 2e-4, "offset {offset}");
    // A pendulum creeping 0.5 mrad/s towards its rest angle stays within
    // the band for the whole window, but it is not at rest: no re-zero.
    let creep = |t: f64| hang_rad + 5e-4 * t;
    let (stages, r) = rest_and_re_zero(creep);
    assert_eq!(stages.last(), Some(&Stage::WaitAtRest));
    assert!(matches!(r, Err(StartupError::Timeout { stage: Stage::WaitAtRest, .. })), "{r:?}");
}

#[test]
fn a_stage_that_does_not_finish_times_out() {
    let m = model();
    let cfg = StartupConfig { timeout_check_s: 0.02, ..Default::default() };
    let mut sm = Startup::new(&m, cfg).unwrap();
    // A railed ADC never passes the sensor check.
    let r = (0..20).map(|_| sm.step(&frame(0, 32767))).find(|r| r.is_err()).unwrap();
    assert!(matches!(r, Err(StartupError::SensorFault(_))), "{r:?}");
}

#[test]
fn full_start_up_on_the_virtual_rig_then_balance() {
    let mut profile = Profile::report_rig();
    // A real pivot has some damping (the report's model has none): the
    // hanging pendulum comes to rest. A potentiometer offset to re-zero.
    profile.set_on(EffectId::PivotDamping, true);
    profile.set("effects.pivot_damping.pivot_damping_n_m_s_per_rad", 0.1).unwrap();
    profile.set_on(EffectId::AngleOffset, true);
    profile.set("effects.angle_offset.angle_offset_rad", 0.03).unwrap();
    let mut rig_cfg = VirtualRigConfig::new(profile.clone());
    rig_cfg.scenario = Scenario { initial: InitialState::fixed([0.08, 0.0, PI, 0.0]), kicks: vec![] };
    // The encoder counts from wherever it powered up (it reads 4321 at the
    // track centre): homing must find where the centre is.
    const TRUE_ZERO_COUNTS: i64 = 4321;
    rig_cfg.encoder_offset_counts = TRUE_ZERO_COUNTS;
    // The person at the rig pushes the cart back from beyond a switch, and
    // after the re-zero lifts the pendulum into range.
    rig_cfg.faults.assist_after_s = Some(12.0);
    // In virtual time: about 40 s of start-up in well under a second, and
    // no stall of this machine in it.
    let mut spec = rig::SimSpec::new();
    spec.rig = rig_cfg;
    let mut sim = rig::Sim::start(&spec).unwrap();
    let model = env_core::Model::from_profile(&profile).unwrap();
    let link = &mut sim.host_link;
    let clock = link.clock();
    let stop = AtomicBool::new(false);
    let mut stages = Vec::new();
    let t0 = clock.now();
    let cfg = StartupConfig { timeout_rest_s: 40.0, timeout_in_range_s: 10.0, ..Default::default() };
    let cal = rig::run_startup(link, &model, cfg, &stop, &mut |s| {
        println!("{:6.2} s: {s:?}", (clock.now() - t0).as_secs_f64());
        stages.push(s)
    })
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        stages,
        [
            Stage::CheckSensors,
            Stage::CheckSigns,
            Stage::HomePlus,
            Stage::HomeMinus,
            Stage::Centre,
            Stage::WaitAtRest,
            Stage::ReZero,
            Stage::WaitInRange,
            Stage::Ready
        ]
    );
    // Homing found the centre to within a millimetre (3 counts).
    let zero_error = cal.encoder_zero_counts - TRUE_ZERO_COUNTS;
    assert!(zero_error.abs() <= 3, "encoder zero {} counts, true {TRUE_ZERO_COUNTS}", cal.encoder_zero_counts);
    // The re-zero found the potentiometer offset (to within noise and one
    // ADC step), averaging out what was left of the swing.
    assert!((cal.angle_offset_rad - 0.03).abs() < 0.001, "offset {}", cal.angle_offset_rad);
    // The balancing loop takes over with that calibration.
    let mut cfg = rig::HostConfig::new(3.0);
    cfg.calibration = cal;
    let mut policy = lqr();
    let rep = rig::run_loop(link, &model, policy.as_mut(), &cfg, None, &stop, &mut |_| {}).unwrap();
    assert_eq!(rep.reason(), &StopReason::Completed, "{}", rep.reason());
    assert!(rep.max_abs_theta_rad < 0.1, "max |theta| {}", rep.max_abs_theta_rad);
    let ep = sim.rig_episodes();
    let x_end = ep[0].true_state.last().unwrap()[0];
    println!(
        "start-up then 3 s balance; zero error {zero_error} counts; offset {:.4} rad; x at the end {x_end:.3} m",
        cal.angle_offset_rad
    );
}
