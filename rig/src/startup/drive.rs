//! The start-up run over a link: one machine step per fresh sensor frame,
//! its action sent as a command, until `Ready`; on every error the motor is
//! zeroed first.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use env_core::Model;

use crate::convert::{AmpCoding, Calibration};
use crate::error::StartupError;
use crate::link::framed::Link;
use crate::link::frames::{CommandFrame, Message};
use crate::link::protocol::{safe_stop, select_fresh};
use crate::stage::Stage;
use crate::startup::config::StartupConfig;
use crate::startup::machine::Startup;

/// Runs start-up over `link` (on its clock), one step per sensor frame,
/// until `Ready`; returns the calibration for the host loop. On every
/// error the motor is zeroed and disabled first ([`safe_stop`],
/// three times, as the host loop does), a link error included.
pub fn run_startup(
    link: &mut Link,
    model: &Model,
    cfg: StartupConfig,
    stop: &AtomicBool,
    on_stage: &mut dyn FnMut(Stage),
) -> Result<Calibration, StartupError> {
    let r = drive(link, model, cfg, stop, on_stage);
    if r.is_err() {
        safe_stop(link, 0);
    }
    r
}

/// How long start-up goes without a sensor frame before it says hello
/// again, and before it gives up.
const HELLO_AFTER: Duration = Duration::from_millis(500);
const NO_FRAMES_FOR: Duration = Duration::from_secs(2);

fn drive(
    link: &mut Link,
    model: &Model,
    cfg: StartupConfig,
    stop: &AtomicBool,
    on_stage: &mut dyn FnMut(Stage),
) -> Result<Calibration, StartupError> {
    let coding = AmpCoding::from_model(model).map_err(|e| StartupError::SensorFault(e.to_string()))?;
    let mut sm = Startup::new(model, cfg).map_err(|e| StartupError::Config(e.to_string()))?;
    let clock = link.clock();
    let link_err = |e: std::io::Error| StartupError::Link(e.to_string());
    let mut got = Vec::new();
    let mut frames = Vec::new();
    let mut last_frame = clock.now();
    let mut last_seq = None;
    let mut stage = sm.stage;
    on_stage(stage);
    link.send(Message::Heartbeat).map_err(link_err)?;
    loop {
        if stop.load(Ordering::Relaxed) {
            return Err(StartupError::Stopped);
        }
        frames.clear();
        link.poll(&mut frames).map_err(link_err)?;
        let now = clock.now();
        got.clear();
        got.extend(frames.drain(..).map(|f| (f, now)));
        let fresh = select_fresh(&got, last_seq);
        for (s, seq, _, _) in &fresh {
            last_seq = Some(*seq);
            let action = sm.step(s)?;
            let (code, _) = coding.encode(action.command);
            let msg = Message::Command(CommandFrame { set_point_code: code, enable: action.enable, sensor_seq: *seq });
            link.send(msg).map_err(link_err)?;
            if sm.stage != stage {
                stage = sm.stage;
                on_stage(stage);
            }
            if stage == Stage::Ready {
                return Ok(sm.calibration);
            }
        }
        if !fresh.is_empty() {
            last_frame = now;
        } else if now - last_frame > HELLO_AFTER {
            link.send(Message::Heartbeat).map_err(link_err)?;
            if now - last_frame > NO_FRAMES_FOR {
                let note = link.silence_note();
                let why = if note.is_empty() { String::new() } else { format!(" ({note})") };
                return Err(StartupError::SensorFault(format!("no sensor frames for 2 s{why}")));
            }
        }
        clock.sleep(Duration::from_micros(300));
    }
}
