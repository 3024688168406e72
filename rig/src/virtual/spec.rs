//! What a simulated rig is made of, and the `sim://?KEY=VALUE&...` query
//! that describes one.

use env_core::{EffectId, InitialState, Scenario};

use crate::check::{within, MAX_SECONDS};
use crate::error::{Error, Result};
use crate::link::guard::Security;
use crate::link::key::Key;
use crate::model::load_profile;
use super::attacker::Attack;
use super::config::VirtualRigConfig;
use super::net::LinkFaults;

/// A stall of the host (its waits that reach `at` return only at
/// `at + length`), or of the virtual rig (its wakes that fall in the stall
/// happen at its end): a thread descheduled by a busy machine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stall {
    pub at_s: f64,
    pub length_s: f64,
}

/// Everything a simulated rig is made of.
#[derive(Debug, Clone)]
pub struct SimSpec {
    pub rig: VirtualRigConfig,
    pub link: LinkFaults,
    pub stalls: Vec<Stall>,
    /// Stalls of the virtual rig's own thread (`rig_stall=AT,SECONDS`): a
    /// real-time virtual rig on a loaded machine, which pauses its
    /// simulated time through them (a rig's firmware does not stall).
    pub rig_stalls: Vec<Stall>,
    /// The host's security (`None`: the rig's, `rig.security`).
    pub host_security: Option<Security>,
    /// A third party on the link (the harness's attacker).
    pub attacks: Vec<Attack>,
}

impl SimSpec {
    /// The report's rig, near upright, no faults; both ends signed with
    /// the simulation's key (`sim://?unsigned=1`: both unsigned).
    pub fn new() -> SimSpec {
        let mut rig = VirtualRigConfig::new(env_core::Profile::report_rig());
        rig.realtime_priority = 0;
        rig.idle_timeout_s = Some(60.0);
        rig.security = Security::Signed(Key::for_simulation(0));
        SimSpec { rig, link: LinkFaults::default(), stalls: Vec::new(), rig_stalls: Vec::new(), host_security: None, attacks: Vec::new() }
    }
}

impl Default for SimSpec {
    fn default() -> Self {
        SimSpec::new()
    }
}

impl PartialEq for SimSpec {
    fn eq(&self, other: &Self) -> bool {
        format!("{self:?}") == format!("{other:?}")
    }
}

fn num(key: &str, v: &str) -> Result<f64> {
    v.parse::<f64>().map_err(|e| Error::config(format!("{key}={v}"), e.to_string()))
}

fn nums(key: &str, v: &str) -> Result<Vec<f64>> {
    v.split(',').map(|x| num(key, x)).collect()
}

impl std::str::FromStr for SimSpec {
    type Err = Error;
    /// `[?]key=value&...`: `profile`, `on` (an effect, repeatable),
    /// `set=PATH:VALUE`, `initial=x,x_dot,theta,theta_dot`, `seed`,
    /// `encoder_offset`, `assist`, the virtual rig's faults (`loss`, `delay`,
    /// `jitter`, `spike_at`, `spike_rad`, `disconnect_at`, `silence_at`,
    /// `malformed_at`, `lift_at`), `unsigned=1`, the link's (`link_loss`,
    /// `link_duplicate`, `link_corrupt`, `link_delay`, `link_jitter`,
    /// `link_cut=AT,SECONDS`), host stalls (`stall=AT,SECONDS`, repeatable)
    /// and stalls of the virtual rig (`rig_stall=AT,SECONDS`, repeatable).
    fn from_str(s: &str) -> Result<SimSpec> {
        let mut spec = SimSpec::new();
        let mut initial = None;
        let f = &mut spec.rig.faults;
        for kv in s.trim_start_matches('?').split('&').filter(|x| !x.is_empty()) {
            let (k, v) = kv.split_once('=').ok_or_else(|| Error::config(kv, "expected KEY=VALUE"))?;
            match k {
                "profile" => spec.rig.profile = load_profile(v)?,
                "on" => {
                    let id = EffectId::from_name(v).ok_or_else(|| Error::config(format!("on={v}"), "unknown effect"))?;
                    spec.rig.profile.set_on(id, true);
                }
                "set" => {
                    let (path, x) = v.split_once(':').ok_or_else(|| Error::config(format!("set={v}"), "expected PATH:VALUE"))?;
                    spec.rig.profile.set(path, num(k, x)?)?;
                }
                "initial" => initial = Some(nums(k, v)?),
                "seed" => spec.rig.seed = v.parse::<u64>().map_err(|e| Error::config(format!("seed={v}"), e.to_string()))?,
                "encoder_offset" => {
                    spec.rig.encoder_offset_counts =
                        v.parse::<i64>().map_err(|e| Error::config(format!("encoder_offset={v}"), e.to_string()))?
                }
                "assist" => f.assist_after_s = Some(num(k, v)?),
                "loss" => f.loss_probability = num(k, v)?,
                "delay" => f.delay_s = num(k, v)?,
                "jitter" => f.jitter_s = num(k, v)?,
                "spike_at" => f.spike_at_s = Some(num(k, v)?),
                "spike_rad" => f.spike_rad = num(k, v)?,
                "disconnect_at" => f.disconnect_at_s = Some(num(k, v)?),
                "silence_at" => f.silence_at_s = Some(num(k, v)?),
                "malformed_at" => f.malformed_at_s = Some(num(k, v)?),
                "lift_at" => f.lift_at_s = Some(num(k, v)?),
                "unsigned" => {
                    if v != "1" {
                        return Err(Error::config(format!("unsigned={v}"), "expected unsigned=1 (both ends unsigned)"));
                    }
                    spec.rig.security = Security::Unsigned;
                }
                "link_loss" => spec.link.loss_probability = num(k, v)?,
                "link_duplicate" => spec.link.duplicate_probability = num(k, v)?,
                "link_corrupt" => spec.link.corrupt_probability = num(k, v)?,
                "link_delay" => spec.link.delay_s = num(k, v)?,
                "link_jitter" => spec.link.jitter_s = num(k, v)?,
                "link_cut" | "stall" | "rig_stall" => {
                    let p = nums(k, v)?;
                    let [a, d] = p[..] else { return Err(Error::config(format!("{k}={v}"), "expected AT,SECONDS")) };
                    if k == "link_cut" {
                        spec.link.cut = Some((a, d));
                    } else {
                        within(&format!("{k} at"), a, 0.0, MAX_SECONDS, "s")?;
                        within(&format!("{k} length"), d, 0.0, 60.0, "s")?;
                        let list = if k == "stall" { &mut spec.stalls } else { &mut spec.rig_stalls };
                        list.push(Stall { at_s: a, length_s: d });
                    }
                }
                _ => return Err(Error::config(k, "unknown key of a sim:// rig")),
            }
        }
        if let Some(s) = initial {
            let [x, xd, th, thd] = s[..] else { return Err(Error::config("initial", format!("expected 4 values, got {}", s.len()))) };
            spec.rig.scenario = Scenario { initial: InitialState::fixed([x, xd, th, thd]), kicks: vec![] };
        }
        spec.rig.faults.seed = spec.rig.seed;
        spec.link.seed = spec.rig.seed ^ 0x5eed;
        Ok(spec)
    }
}
