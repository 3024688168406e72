//! The start-up state machine: reversed sensors are caught during the sign
//! check; against the virtual rig the whole sequence runs (hanging at rest,
//! centring, re-zero of a potentiometer offset, lifted into range) and hands
//! a calibration to the balancing loop.

mod common;

use std::f64::consts::PI;
use std::sync::atomic::{AtomicBool, Ordering};

use common::*;
use env_core::{EffectId, InitialState, Profile, Scenario};
use rig::host::{self, StopReason};
use rig::protocol::{FaultCode, SensorFrame};
use rig::startup::{self, Stage, Startup, StartupConfig, StartupError};
use rig::transport::{Link, UdpTransport};
use rig::virtual_rig::{self, VirtualRigConfig};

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
    assert_eq!(sign_check(2, 3).unwrap(), Stage::Home);
    assert!(matches!(sign_check(-2, 3), Err(StartupError::EncoderReversed { .. })));
    assert!(matches!(sign_check(2, -3), Err(StartupError::PotentiometerReversed { .. })));
    assert!(matches!(sign_check(0, 3), Err(StartupError::NoMotion { .. })));
    let e = sign_check(-2, 3).unwrap_err().to_string();
    assert!(e.contains("encoder reversed"), "{e}");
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
    let _g = serial();
    let mut profile = Profile::report_rig();
    // A real pivot has some damping (the report's model has none): the
    // hanging pendulum comes to rest. A potentiometer offset to re-zero.
    profile.set_on(EffectId::PivotDamping, true);
    profile.set("effects.pivot_damping.pivot_damping_n_m_s_per_rad", 1.0).unwrap();
    profile.set_on(EffectId::AngleOffset, true);
    profile.set("effects.angle_offset.angle_offset_rad", 0.03).unwrap();
    let mut rig_cfg = VirtualRigConfig::new(profile.clone());
    rig_cfg.scenario = Scenario { initial: InitialState::fixed([0.08, 0.0, PI, 0.0]), kicks: vec![] };
    rig_cfg.faults.lift_at_s = Some(8.0);
    rig_cfg.max_episodes = Some(1);
    rig_cfg.idle_timeout_s = Some(5.0);
    let virtual_rig::Loopback { addr, stop: rig_stop, thread: rig } = virtual_rig::spawn_loopback(rig_cfg).unwrap();
    let model = env_core::Batch::new(profile, Scenario::default(), 1, 0).unwrap().slot(0).model;
    let mut link = Link::new(Box::new(UdpTransport::connect(addr).unwrap()));
    let stop = AtomicBool::new(false);
    let mut stages = Vec::new();
    let t0 = std::time::Instant::now();
    let cfg = StartupConfig { timeout_rest_s: 7.0, timeout_in_range_s: 10.0, ..Default::default() };
    let cal = startup::run(&mut link, &model, cfg, &stop, &mut |s| {
        println!("{:6.2} s: {s:?}", t0.elapsed().as_secs_f64());
        stages.push(s)
    })
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        stages,
        [Stage::CheckSensors, Stage::CheckSigns, Stage::Home, Stage::Centre, Stage::WaitAtRest, Stage::ReZero, Stage::WaitInRange, Stage::Ready]
    );
    // The re-zero found the potentiometer offset (to within noise and one ADC step).
    assert!((cal.angle_offset_rad - 0.03).abs() < 0.002, "offset {}", cal.angle_offset_rad);
    // The balancing loop takes over with that calibration.
    let mut cfg = tolerant(3.0);
    cfg.calibration = cal;
    let mut policy = lqr();
    let rep = host::run(&mut link, &model, policy.as_mut(), &cfg, None, &stop, &mut |_| {}).unwrap();
    assert_eq!(rep.reason(), &StopReason::Completed, "{}", rep.reason());
    assert!(rep.max_abs_theta_rad < 0.1, "max |theta| {}", rep.max_abs_theta_rad);
    let ep = rig.join().unwrap().unwrap();
    rig_stop.store(true, Ordering::Relaxed);
    let x_end = ep[0].true_state.last().unwrap()[0];
    println!("start-up then 3 s balance; offset {:.4} rad; x at the end {x_end:.3} m", cal.angle_offset_rad);
}
