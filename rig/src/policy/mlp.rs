//! A stable-baselines3 MLP policy evaluated in Rust, so that no Python runs
//! in the 200 Hz loop.
//!
//! `cartpend export MODEL.zip` writes the policy's deterministic actor to a
//! small versioned JSON file ([`FORMAT`], [`VERSION`]); [`MlpPolicy`] loads
//! it, checks it completely (shapes, finiteness, ranges: an error names the
//! field) and evaluates it with preallocated nalgebra buffers, so a call
//! allocates nothing. The pipeline is the one the policy was trained
//! behind, step by step:
//!
//! 1. observation: env-core's [`Observer`] (the simulator's own code) fed
//!    the measured reading `[x, x_dot, theta, theta_dot]` and the command
//!    sent the period before: the reading (`measured`), the last k readings
//!    and commands (`history`) or the EKF estimate (`estimate`), laid out
//!    `raw` or `trig` (`[x, x_dot, cos theta, sin theta, theta_dot]`),
//!    clipped to the env's bounds, as float32; then the task's own entries
//!    (Track: x_ref(t) and dx_ref/dt, from the file's `observation.reference`,
//!    at the loop's time);
//! 2. normalisation (VecNormalize): `clip((obs - mean) / sqrt(var + eps), +-clip_obs)`;
//! 3. the MLP: `y = act(W x + b)` per layer;
//! 4. action: optional clamp of the mean to +-clip_mean (SAC with gSDE:
//!    SB3's Hardtanh before the squash), optional tanh squash, then clip to
//!    the action box (PPO) or rescale from [-1, 1] to it (SAC);
//! 5. command: `clip(action, box) * command_scale` (A or V).

use std::path::Path;

use nalgebra::{DMatrix, DVector};
use serde::de::{self, Deserializer, Visitor};
use serde::Deserialize;

use env_core::{Layout, Model, ObsKind, Observer, Reference};

use crate::error::Error;
use crate::model::load_profile;
use crate::policy::interface::Policy;

/// The `format` field every policy file carries.
pub const FORMAT: &str = "cartpend-mlp-policy";
/// The file version this build reads.
pub const VERSION: u64 = 1;

// ---------------------------------------------------------------- file format

/// A JSON number, or Python's non-finite tokens (`NaN`, `Infinity`) quoted by
/// [`quote_non_finite`]: read so validation can name the field that holds it.
#[derive(Clone, Copy, Debug)]
struct Num(f64);

impl<'de> Deserialize<'de> for Num {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Num;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Num, E> {
                Ok(Num(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Num, E> {
                Ok(Num(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Num, E> {
                Ok(Num(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Num, E> {
                match v {
                    "NaN" => Ok(Num(f64::NAN)),
                    "Infinity" => Ok(Num(f64::INFINITY)),
                    "-Infinity" => Ok(Num(f64::NEG_INFINITY)),
                    _ => Err(E::invalid_type(de::Unexpected::Str(v), &self)),
                }
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSpec {
    /// Checked by [`check_header`] before the rest is read.
    #[allow(dead_code)]
    format: String,
    #[allow(dead_code)]
    version: u64,
    /// Where the file came from (algorithm, model path, SB3 version): for people.
    #[serde(default)]
    #[allow(dead_code)]
    source: serde_json::Value,
    actuation: String,
    observation: ObsSpec,
    normalization: Option<NormSpec>,
    layers: Vec<LayerSpec>,
    action: ActionSpec,
    command: CommandSpec,
    operating_range_rad: Num,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObsSpec {
    kind: String,
    layout: String,
    #[serde(default)]
    history_length: Option<u64>,
    width: u64,
    /// One reading's entries are clipped to +-bound (one per entry of the layout).
    bound: Vec<Num>,
    /// The amplifier range (A or V) the observer normalises commands by (`history`).
    command_limit: Num,
    /// Track's reference: the observation ends with x_ref(t) and its rate.
    #[serde(default)]
    reference: Option<RefSpec>,
}

/// x_ref(t) = amplitude sin(2 pi t / period), as env-core's [`Reference`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RefSpec {
    amplitude_m: Num,
    period_s: Num,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NormSpec {
    mean: Vec<Num>,
    var: Vec<Num>,
    epsilon: Num,
    clip_obs: Num,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LayerSpec {
    /// Row-major, `out x in` (torch's `Linear.weight`).
    weight: Vec<Vec<Num>>,
    bias: Vec<Num>,
    activation: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ActionSpec {
    /// `none` or `tanh`, applied to the network's output.
    squash: String,
    /// `clip` (to the box) or `rescale` (from [-1, 1] to the box).
    map: String,
    low: Vec<Num>,
    high: Vec<Num>,
    /// SAC with gSDE clamps the network's mean to +-clip_mean before the
    /// tanh (SB3's `Hardtanh`); absent otherwise.
    #[serde(default)]
    clip_mean: Option<Num>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CommandSpec {
    /// `normalized` (command = action * scale, scale = the amplifier limit) or `physical` (scale 1).
    units: String,
    scale: Num,
}

/// Python's `json` writes NaN and infinities as bare `NaN`, `Infinity`,
/// `-Infinity`, which are not JSON: quote them (outside strings) so they
/// parse, and validation can say which field holds one.
fn quote_non_finite(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 16);
    let mut in_str = false;
    let mut escaped = false;
    let mut rest = text;
    while let Some(c) = rest.chars().next() {
        if in_str {
            in_str = c != '"' || escaped;
            escaped = c == '\\' && !escaped;
        } else if c == '"' {
            in_str = true;
        } else if let Some(tok) = ["-Infinity", "Infinity", "NaN"].iter().find(|t| rest.starts_with(**t)) {
            out.push('"');
            out.push_str(tok);
            out.push('"');
            rest = &rest[tok.len()..];
            continue;
        }
        out.push(c);
        rest = &rest[c.len_utf8()..];
    }
    out
}

// ---------------------------------------------------------------- validation

// A bad value of the file is an `Error::Config` whose field is its JSON path.

fn finite(field: &str, v: Num) -> crate::error::Result<f64> {
    if v.0.is_finite() {
        Ok(v.0)
    } else {
        Err(Error::config(field, format!("must be a finite number, got {}", v.0)))
    }
}

fn positive(field: &str, v: Num) -> crate::error::Result<f64> {
    let x = finite(field, v)?;
    if x > 0.0 {
        Ok(x)
    } else {
        Err(Error::config(field, format!("must be > 0, got {x}")))
    }
}

/// Largest command scale or limit a policy file may give, in the rig's
/// units (A or V): the amplifier's limit when the policy drives the same
/// amplifier, else a bound no amplifier of this rig comes near (the drive
/// mismatch itself is [`MlpPolicy::check_model`]'s to name).
fn command_bound(model: &Model, actuation: &str) -> (f64, &'static str) {
    let amp = model.amp.limit;
    if model.actuation.as_str() == actuation && amp.is_finite() && amp > 0.0 {
        (amp, "(A or V: the rig profile's amplifier limit)")
    } else {
        (MAX_COMMAND, "(A or V)")
    }
}

/// A bound on command scales and limits beyond any amplifier of this rig, A or V.
const MAX_COMMAND: f64 = 1000.0;

/// `v` in `(0, hi]` (`hi` itself give or take a rounding: files carry the
/// amplifier limit as exported), or an error naming `field` and the range.
fn positive_at_most(field: &str, v: Num, hi: f64, unit: &str) -> crate::error::Result<f64> {
    let x = v.0;
    if x.is_finite() && x > 0.0 && x <= hi * (1.0 + 1e-9) {
        Ok(x.min(hi))
    } else {
        Err(Error::config(field, format!("must be a finite number in (0, {hi}] {unit}, got {x}")))
    }
}

fn finite_vec(field: &str, v: &[Num], len: usize) -> crate::error::Result<Vec<f64>> {
    if v.len() != len {
        return Err(Error::config(field, format!("expected {len} entries, got {}", v.len())));
    }
    v.iter().enumerate().map(|(i, x)| finite(&format!("{field}[{i}]"), *x)).collect()
}

/// One of `allowed`, or an error naming the field and the choices.
fn one_of<'a>(field: &str, v: &'a str, allowed: &[&str]) -> crate::error::Result<&'a str> {
    if allowed.contains(&v) {
        Ok(v)
    } else {
        let list: Vec<String> = allowed.iter().map(|a| format!("{a:?}")).collect();
        Err(Error::config(field, format!("must be one of {}, got {v:?}", list.join(", "))))
    }
}

/// Nonlinearity after a layer.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Activation {
    Identity,
    Tanh,
    Relu,
    Elu,
    LeakyRelu,
}

impl Activation {
    fn parse(field: &str, s: &str) -> crate::error::Result<Self> {
        Ok(match one_of(field, s, &["identity", "tanh", "relu", "elu", "leaky_relu"])? {
            "identity" => Activation::Identity,
            "tanh" => Activation::Tanh,
            "relu" => Activation::Relu,
            "elu" => Activation::Elu,
            _ => Activation::LeakyRelu,
        })
    }

    /// torch's definitions (ELU alpha 1, leaky slope 0.01: the module defaults).
    fn apply(self, v: &mut DVector<f64>) {
        match self {
            Activation::Identity => {}
            Activation::Tanh => v.apply(|x| *x = x.tanh()),
            Activation::Relu => v.apply(|x| *x = x.max(0.0)),
            Activation::Elu => v.apply(|x| *x = if *x > 0.0 { *x } else { x.exp_m1() }),
            Activation::LeakyRelu => v.apply(|x| *x = if *x >= 0.0 { *x } else { 0.01 * *x }),
        }
    }
}

#[derive(Clone)]
struct Layer {
    weight: DMatrix<f64>,
    bias: DVector<f64>,
    activation: Activation,
    /// This layer's output, preallocated.
    out: DVector<f64>,
}

fn layer(i: usize, s: &LayerSpec, in_width: usize) -> crate::error::Result<Layer> {
    let f = format!("layers[{i}]");
    let rows = s.weight.len();
    if rows == 0 {
        return Err(Error::config(format!("{f}.weight"), "must have at least one row"));
    }
    let mut w = DMatrix::zeros(rows, in_width);
    for (r, row) in s.weight.iter().enumerate() {
        if row.len() != in_width {
            return Err(Error::config(
                format!("{f}.weight[{r}]"),
                format!(
                    "expected {in_width} columns (the width of {}), got {}",
                    if i == 0 { "the observation".to_string() } else { format!("layers[{}]", i - 1) },
                    row.len()
                ),
            ));
        }
        for (c, v) in row.iter().enumerate() {
            w[(r, c)] = finite(&format!("{f}.weight[{r}][{c}]"), *v)?;
        }
    }
    let bias = DVector::from_vec(finite_vec(&format!("{f}.bias"), &s.bias, rows)?);
    let activation = Activation::parse(&format!("{f}.activation"), &s.activation)?;
    Ok(Layer { weight: w, bias, activation, out: DVector::zeros(rows) })
}

/// VecNormalize's observation transform, with `1 / sqrt(var + eps)` precomputed.
#[derive(Clone)]
struct Normalization {
    mean: Vec<f64>,
    std: Vec<f64>,
    clip: f64,
}

fn normalization(s: &NormSpec, width: usize) -> crate::error::Result<Normalization> {
    let mean = finite_vec("normalization.mean", &s.mean, width)?;
    let var = finite_vec("normalization.var", &s.var, width)?;
    if let Some(i) = var.iter().position(|v| *v < 0.0) {
        return Err(Error::config(format!("normalization.var[{i}]"), format!("must be >= 0, got {}", var[i])));
    }
    let eps = positive("normalization.epsilon", s.epsilon)?;
    let clip = positive("normalization.clip_obs", s.clip_obs)?;
    Ok(Normalization { mean, std: var.iter().map(|v| (v + eps).sqrt()).collect(), clip })
}

/// The file's reference (Track), checked as env-core's task spec checks it.
fn reference(s: &ObsSpec) -> crate::error::Result<Option<Reference>> {
    let Some(r) = &s.reference else { return Ok(None) };
    let amplitude_m = positive("observation.reference.amplitude_m", r.amplitude_m)?;
    let period_s = positive("observation.reference.period_s", r.period_s)?;
    Ok(Some(Reference { amplitude_m, period_s }))
}

/// The observer the file asks for, on the rig's `model` (the estimator's physics).
fn observer(s: &ObsSpec, model: &Model, actuation: &str) -> crate::error::Result<Observer> {
    let name = one_of("observation.kind", &s.kind, &["measured", "state", "history", "estimate"])?;
    if name == "state" {
        return Err(Error::config(
            "observation.kind",
            "\"state\" (the true state) is a simulator's observation; a rig only \
             measures: train with \"measured\", \"history\" or \"estimate\" to deploy",
        ));
    }
    let k = match (name, s.history_length) {
        ("history", Some(k)) => k as usize,
        ("history", None) => return Err(Error::config("observation.history_length", "required for kind \"history\"")),
        (_, None) => 0,
        (_, Some(_)) => {
            return Err(Error::config("observation.history_length", format!("only for kind \"history\"; must be null for {name:?}")))
        }
    };
    // env-core names the field within the observation: put it under `observation.`.
    let within = |e: env_core::ConfigError| Error::config(format!("observation.{}", e.field), e.message);
    let kind = ObsKind::parse(name, k).map_err(within)?;
    let layout = Layout::parse(one_of("observation.layout", &s.layout, &["raw", "trig"])?).map_err(within)?;
    let w = layout.width();
    if s.bound.len() != w {
        return Err(Error::config(
            "observation.bound",
            format!("layout {:?} has {w} entries per reading, got {}", s.layout, s.bound.len()),
        ));
    }
    let bound = (0..w).map(|i| positive(&format!("observation.bound[{i}]"), s.bound[i])).collect::<Result<Vec<_>, _>>()?;
    let (hi, unit) = command_bound(model, actuation);
    let limit = positive_at_most("observation.command_limit", s.command_limit, hi, unit)?;
    let obs = Observer::new(kind, layout, model, limit)
        .and_then(|o| o.with_reading_bounds(&bound))
        .map_err(|e| Error::config("observation", e.to_string()))?;
    let extra = if s.reference.is_some() { Reference::ENTRIES } else { 0 };
    if s.width as usize != obs.width() + extra {
        let with = if extra > 0 { " with a reference" } else { "" };
        return Err(Error::config(
            "observation.width",
            format!("kind {name:?} in layout {:?}{with} has {} entries, got {}", s.layout, obs.width() + extra, s.width),
        ));
    }
    Ok(obs)
}

/// The action post-processing and its scaling to the command.
#[derive(Clone)]
struct ActionMap {
    clip_mean: Option<f64>,
    squash_tanh: bool,
    rescale: bool,
    low: f64,
    high: f64,
    command_scale: f64,
}

fn action_map(a: &ActionSpec, c: &CommandSpec, out_width: usize, bound: (f64, &str)) -> crate::error::Result<ActionMap> {
    if out_width != 1 {
        return Err(Error::config("layers", format!("the last layer must have 1 output (the command), got {out_width}")));
    }
    let squash_tanh = one_of("action.squash", &a.squash, &["none", "tanh"])? == "tanh";
    let clip_mean = a.clip_mean.map(|c| positive("action.clip_mean", c)).transpose()?;
    let rescale = one_of("action.map", &a.map, &["clip", "rescale"])? == "rescale";
    let low = finite_vec("action.low", &a.low, 1)?[0];
    let high = finite_vec("action.high", &a.high, 1)?[0];
    if low >= high {
        return Err(Error::config("action.low, action.high", format!("must satisfy low < high, got [{low}, {high}]")));
    }
    let units = one_of("command.units", &c.units, &["normalized", "physical"])?;
    let command_scale = positive_at_most("command.scale", c.scale, bound.0, bound.1)?;
    if units == "physical" && command_scale != 1.0 {
        return Err(Error::config(
            "command.scale",
            format!("must be 1 for units \"physical\" (the action is the command), got {command_scale}"),
        ));
    }
    Ok(ActionMap { clip_mean, squash_tanh, rescale, low, high, command_scale })
}

impl ActionMap {
    /// The env's action (float32, as SB3's `predict` returns it) from the network's output.
    fn action(&self, y: f64) -> f64 {
        let y = self.clip_mean.map_or(y, |c| y.clamp(-c, c));
        let a = if self.squash_tanh { y.tanh() } else { y };
        let a = if self.rescale { self.low + 0.5 * (a + 1.0) * (self.high - self.low) } else { a.clamp(self.low, self.high) };
        a as f32 as f64
    }

    /// The command (A or V): the env clips the action to its box, then scales it.
    fn command(&self, action: f64) -> f64 {
        action.clamp(self.low, self.high) * self.command_scale
    }
}

// ---------------------------------------------------------------- the policy

/// An exported SB3 MLP policy as a [`Policy`] of the host loop.
#[derive(Clone)]
pub struct MlpPolicy {
    name: String,
    actuation: String,
    range_rad: f64,
    obs: Observer,
    /// Track's reference, written after the observer's entries.
    reference: Option<Reference>,
    /// The control period, s: the time of a cycle when the loop gives none.
    period_s: f64,
    /// Cycles since the run's first reading.
    cycle: u64,
    /// Whether the observer has seen this run's first reading ([`Policy::reset`] clears it).
    primed: bool,
    /// The command sent last period, clipped to the amplifier range: the observer's input.
    last_command: f64,
    norm: Option<Normalization>,
    layers: Vec<Layer>,
    action: ActionMap,
    /// The observation as the env writes it (float32).
    obs_f32: Vec<f32>,
    /// The network's input (normalised), preallocated.
    input: DVector<f64>,
}

impl MlpPolicy {
    /// Loads and checks a policy file written by `cartpend export`, for a
    /// rig described by `model` (the estimator's physics). Any fault of
    /// the file is an [`Error::Policy`] that names it ([`Error::Io`] if it
    /// cannot be read).
    pub fn from_path(path: &Path, model: &Model) -> crate::error::Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(format!("cannot read policy file {}", path.display()), e))?;
        // `MODEL.policy.json` (the export's default name) is `mlp:MODEL`.
        let stem = path.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
        let name = format!("mlp:{}", stem.strip_suffix(".policy").unwrap_or(&stem));
        Self::from_json(&text, &name, model).map_err(|e| Error::Policy(format!("policy file {}: {e}", path.display())))
    }

    /// Loads and checks a policy from its JSON text: a bad value is an
    /// [`Error::Config`] naming its field, text that is not a policy file
    /// an [`Error::Policy`].
    pub fn from_json(text: &str, name: &str, model: &Model) -> crate::error::Result<Self> {
        let text = quote_non_finite(text);
        check_header(&text)?;
        let spec: FileSpec = serde_json::from_str(&text).map_err(|e| Error::Policy(format!("not a valid policy file: {e}")))?;
        Self::from_spec(spec, name, model)
    }

    fn from_spec(s: FileSpec, name: &str, model: &Model) -> crate::error::Result<Self> {
        let actuation = one_of("actuation", &s.actuation, &["current", "voltage"])?.to_string();
        // Bounded as --angle-range is: beyond pi the angle stop never fires
        // (10 rad let the pendulum fall to 3.14 rad and the run "complete").
        let range_rad = positive_at_most("operating_range_rad", s.operating_range_rad, std::f64::consts::PI, "rad")?;
        let obs = observer(&s.observation, model, &actuation)?;
        let reference = reference(&s.observation)?;
        let width = obs.width() + reference.map_or(0, |_| Reference::ENTRIES);
        let norm = s.normalization.as_ref().map(|n| normalization(n, width)).transpose()?;
        if s.layers.is_empty() {
            return Err(Error::config("layers", "must hold at least one layer (the output layer)"));
        }
        let mut layers = Vec::with_capacity(s.layers.len());
        let mut in_width = width;
        for (i, l) in s.layers.iter().enumerate() {
            let l = layer(i, l, in_width)?;
            in_width = l.out.len();
            layers.push(l);
        }
        let last = s.layers.len() - 1;
        if layers[last].activation != Activation::Identity {
            return Err(Error::config(
                format!("layers[{last}].activation"),
                format!("the output layer must be \"identity\", got {:?}", s.layers[last].activation),
            ));
        }
        let action = action_map(&s.action, &s.command, in_width, command_bound(model, &actuation))?;
        Ok(MlpPolicy {
            name: name.to_string(),
            actuation,
            range_rad,
            obs,
            reference,
            period_s: model.period_s,
            cycle: 0,
            primed: false,
            last_command: 0.0,
            norm,
            layers,
            action,
            obs_f32: vec![0.0; width],
            input: DVector::zeros(width),
        })
    }

    /// Loads a policy file for a deployment on a rig described by `profile`
    /// (built-in name or TOML path), checking the two fit together.
    pub fn for_rig(path: &Path, profile: &str) -> crate::error::Result<Self> {
        let prof = load_profile(profile)?;
        let model = Model::from_profile(&prof)?;
        let p = Self::from_path(path, &model)?;
        p.check_model(&model).map_err(|e| Error::Policy(format!("policy file {} on profile {profile}: {e}", path.display())))?;
        Ok(p)
    }

    /// The drive the policy was trained for: `current` or `voltage`.
    pub fn actuation(&self) -> &str {
        &self.actuation
    }

    /// Checks the policy fits the rig's model: its commands are in the
    /// model's unit only if both have the same drive.
    pub fn check_model(&self, model: &Model) -> crate::error::Result<()> {
        let rig = model.actuation.as_str();
        if rig != self.actuation {
            return Err(Error::config(
                "actuation",
                format!("the policy was trained for the {} drive, the rig profile drives the amplifier in {rig} mode", self.actuation),
            ));
        }
        Ok(())
    }

    /// The observation the last `act` fed the network (before normalisation).
    pub fn last_observation(&self) -> &[f32] {
        &self.obs_f32
    }

    /// Width of the network's observation.
    pub fn obs_width(&self) -> usize {
        self.obs_f32.len()
    }

    /// The env's action for an observation the env gave (`obs_width` entries,
    /// before normalisation): what SB3's `predict(obs, deterministic=True)` returns.
    pub fn action_for_obs(&mut self, obs: &[f32]) -> crate::error::Result<f64> {
        if obs.len() != self.obs_width() {
            return Err(Error::config("obs", format!("expected {} entries, got {}", self.obs_width(), obs.len())));
        }
        self.obs_f32.copy_from_slice(obs);
        Ok(self.forward())
    }

    /// Normalises `obs_f32` into `input`, runs the layers, maps the output to the action.
    fn forward(&mut self) -> f64 {
        for (k, v) in self.obs_f32.iter().enumerate() {
            let x = *v as f64;
            let x = match &self.norm {
                // numpy computes in float64; torch then reads float32.
                Some(n) => ((x - n.mean[k]) / n.std[k]).clamp(-n.clip, n.clip) as f32 as f64,
                None => x,
            };
            self.input[k] = x;
        }
        for i in 0..self.layers.len() {
            let (before, rest) = self.layers.split_at_mut(i);
            let l = &mut rest[0];
            let x = if i == 0 { &self.input } else { &before[i - 1].out };
            l.out.copy_from(&l.bias);
            l.out.gemv(1.0, &l.weight, x, 1.0);
            l.activation.apply(&mut l.out);
        }
        let y = self.layers[self.layers.len() - 1].out[0];
        self.action.action(y)
    }
}

/// Checks `format` and `version` first, so a file of another version gets
/// that said rather than a complaint about its fields.
fn check_header(text: &str) -> crate::error::Result<()> {
    #[derive(Deserialize)]
    struct Header {
        format: Option<String>,
        version: Option<serde_json::Value>,
    }
    let h: Header = serde_json::from_str(text).map_err(|e| Error::Policy(format!("not a JSON policy file: {e}")))?;
    match h.format.as_deref() {
        Some(FORMAT) => {}
        Some(f) => return Err(Error::config("format", format!("expected {FORMAT:?}, got {f:?}"))),
        None => return Err(Error::config("format", format!("missing; a policy file from `cartpend export` says {FORMAT:?}"))),
    }
    match h.version.as_ref().and_then(|v| v.as_u64()) {
        Some(VERSION) => Ok(()),
        Some(v) => Err(Error::config(
            "version",
            format!("this build reads version {VERSION}, the file is version {v} (export it again with this cartpend)"),
        )),
        None => Err(Error::config("version", format!("must be the integer {VERSION}, got {:?}", h.version))),
    }
}

impl Policy for MlpPolicy {
    /// As [`Policy::act_at`] at the time the run's cycle count gives
    /// (cycle k at k periods, as the env's step count does).
    fn act(&mut self, reading: &[f64; 4]) -> f64 {
        self.act_at(reading, f64::NAN)
    }

    /// Feeds the observer (the run's first reading primes it, as an env's
    /// reset does; then each reading comes with the command sent the period
    /// before), writes the observation (and the reference at `t_s`, or at
    /// the cycle's time if `t_s` is not finite), evaluates the network.
    fn act_at(&mut self, reading: &[f64; 4], t_s: f64) -> f64 {
        if self.primed {
            self.obs.update(reading, self.last_command);
        } else {
            self.obs.reset(reading);
            self.primed = true;
            self.cycle = 0;
        }
        let t_s = if t_s.is_finite() { t_s } else { self.cycle as f64 * self.period_s };
        self.cycle += 1;
        let rig_width = self.obs.width();
        self.obs.write(&mut self.obs_f32[..rig_width]);
        if let Some(r) = &self.reference {
            r.write_entries(t_s, &mut self.obs_f32[rig_width..]);
        }
        let a = self.forward();
        let u = self.action.command(a);
        let lim = self.obs.command_limit();
        self.last_command = u.clamp(-lim, lim);
        u
    }

    fn reset(&mut self) {
        self.primed = false;
        self.cycle = 0;
        self.last_command = 0.0;
    }

    fn name(&self) -> String {
        self.name.clone()
    }

    fn operating_range_rad(&self) -> f64 {
        self.range_rad
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A valid file: 4 -> 3 (tanh) -> 1, PPO style.
    fn good() -> serde_json::Value {
        serde_json::json!({
            "format": FORMAT, "version": 1, "source": {"algo": "ppo"}, "actuation": "current",
            "observation": {"kind": "measured", "layout": "raw", "history_length": null, "width": 4,
                            "bound": [1.0, 10.0, std::f64::consts::PI, 50.0], "command_limit": 12.0},
            "normalization": {"mean": [0.0, 0.0, 0.1, 0.0], "var": [1.0, 4.0, 0.25, 1.0], "epsilon": 1e-8, "clip_obs": 10.0},
            "layers": [
                {"weight": [[0.1, 0.2, 0.3, 0.4], [-0.1, 0.0, 0.5, 0.2], [0.0, 1.0, 0.0, -1.0]], "bias": [0.0, 0.1, -0.1], "activation": "tanh"},
                {"weight": [[1.0, -2.0, 0.5]], "bias": [0.05], "activation": "identity"}
            ],
            "action": {"squash": "none", "map": "clip", "low": [-1.0], "high": [1.0]},
            "command": {"units": "normalized", "scale": 12.0},
            "operating_range_rad": 0.5
        })
    }

    fn model() -> Model {
        Model::from_profile(&env_core::Profile::report_rig()).unwrap()
    }

    fn load(v: &serde_json::Value) -> crate::error::Result<MlpPolicy> {
        MlpPolicy::from_json(&v.to_string(), "t", &model())
    }

    fn err_of(v: &serde_json::Value) -> String {
        match load(v) {
            Ok(_) => panic!("expected an error"),
            Err(e) => e.to_string(),
        }
    }

    /// A Track file: the observation ends with x_ref and dx_ref/dt at the
    /// loop's time, or at k periods on the k-th cycle when no time is given.
    #[test]
    fn track_reference_entries_follow_the_loop_time() {
        let mut v = good();
        v["observation"]["width"] = serde_json::json!(6);
        v["observation"]["reference"] = serde_json::json!({"amplitude_m": 0.2, "period_s": 8.0});
        v["normalization"] = serde_json::Value::Null;
        v["layers"][0]["weight"] = serde_json::json!([[0.1, 0.2, 0.3, 0.4, 1.0, 0.5], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]);
        let mut p = load(&v).unwrap();
        let want = Reference { amplitude_m: 0.2, period_s: 8.0 };
        let r = [0.0, 0.0, 0.0, 0.0];
        for k in 0..3 {
            p.act(&r);
            let t = k as f64 * 0.005;
            assert_eq!(p.last_observation()[4..], [want.at(t) as f32, want.rate_m_s(t) as f32]);
        }
        p.act_at(&r, 2.0);
        assert_eq!(p.last_observation()[4..], [want.at(2.0) as f32, want.rate_m_s(2.0) as f32]);
        p.reset();
        p.act(&r);
        assert_eq!(p.last_observation()[4..], [0.0, want.rate_m_s(0.0) as f32]);
        v["observation"]["width"] = serde_json::json!(4);
        assert!(err_of(&v).contains("observation.width: kind \"measured\" in layout \"raw\" with a reference has 6 entries, got 4"), "{}", err_of(&v));
        v["observation"]["width"] = serde_json::json!(6);
        v["observation"]["reference"]["period_s"] = serde_json::json!("NaN");
        assert!(err_of(&v).contains("observation.reference.period_s"), "{}", err_of(&v));
    }

    #[test]
    fn range_scale_and_limit_are_bounded_like_the_angle_range_and_the_amplifier() {
        // Issue 34: operating_range_rad 10 let the pendulum fall and the run
        // "complete"; a scale or limit of 1e6 was accepted.
        let cases: [(&[&str], serde_json::Value, &str); 7] = [
            (&["operating_range_rad"], serde_json::json!(10.0), "operating_range_rad: must be a finite number in (0, 3.14159265358979"),
            (&["operating_range_rad"], serde_json::json!("Infinity"), "operating_range_rad: must be a finite number"),
            (&["operating_range_rad"], serde_json::json!(0.0), "operating_range_rad: must be a finite number in (0,"),
            (&["command", "scale"], serde_json::json!(1e6), "command.scale: must be a finite number in (0, 12] (A or V: the rig profile's amplifier limit), got 1000000"),
            (&["command", "scale"], serde_json::json!("NaN"), "command.scale: must be a finite number"),
            (&["observation", "command_limit"], serde_json::json!(1e6), "observation.command_limit: must be a finite number in (0, 12] (A or V"),
            (&["observation", "command_limit"], serde_json::json!("-Infinity"), "observation.command_limit: must be a finite number"),
        ];
        for (path, value, want) in cases {
            let mut v = good();
            let mut at = &mut v;
            for k in &path[..path.len() - 1] {
                at = &mut at[*k];
            }
            at[path[path.len() - 1]] = value.clone();
            let e = err_of(&v);
            assert!(e.contains(want) && e.contains("amplifier limit") == (path[0] != "operating_range_rad"), "{path:?} = {value}: {e}");
        }
        // The amplifier limit and pi themselves are in range.
        let mut v = good();
        v["operating_range_rad"] = serde_json::json!(std::f64::consts::PI);
        assert!(load(&v).is_ok());
    }

    #[test]
    fn a_good_file_evaluates_by_hand() {
        let mut p = load(&good()).unwrap();
        let r = [0.2, -1.0, 0.35, 2.0];
        let n: [f64; 4] = [0.2, -0.5, 0.5, 2.0]; // (r - mean) / sqrt(var)
        let h = [
            (0.1 * n[0] + 0.2 * n[1] + 0.3 * n[2] + 0.4 * n[3]).tanh(),
            (-0.1 * n[0] + 0.5 * n[2] + 0.2 * n[3] + 0.1).tanh(),
            (n[1] - n[3] - 0.1).tanh(),
        ];
        let y: f64 = h[0] - 2.0 * h[1] + 0.5 * h[2] + 0.05;
        let want = y.clamp(-1.0, 1.0) * 12.0;
        assert!((p.act(&r) - want).abs() < 1e-5, "{} vs {want}", p.act(&r));
    }

    #[test]
    fn readings_are_clipped_to_the_bounds_and_commands_to_the_box() {
        let mut v = good();
        v["normalization"] = serde_json::Value::Null;
        v["layers"] = serde_json::json!([{"weight": [[100.0, 0.0, 0.0, 0.0]], "bias": [0.0], "activation": "identity"}]);
        let mut p = load(&v).unwrap();
        assert_eq!(p.act(&[0.005, 0.0, 0.0, 0.0]), 0.5 * 12.0);
        assert_eq!(p.act(&[7.0, 0.0, 0.0, 0.0]), 12.0);
        // bound 1 m on x: 1.0 * 100 -> clipped to the box
        v["layers"] = serde_json::json!([{"weight": [[0.5, 0.0, 0.0, 0.0]], "bias": [0.0], "activation": "identity"}]);
        let mut p = load(&v).unwrap();
        assert_eq!(p.act(&[3.0, 0.0, 0.0, 0.0]), 0.5 * 12.0);
    }

    #[test]
    fn sac_squashes_then_rescales() {
        let mut v = good();
        v["normalization"] = serde_json::Value::Null;
        v["layers"] = serde_json::json!([{"weight": [[0.0, 0.0, 1.0, 0.0]], "bias": [0.0], "activation": "identity"}]);
        v["action"] = serde_json::json!({"squash": "tanh", "map": "rescale", "low": [-2.0], "high": [2.0]});
        v["command"] = serde_json::json!({"units": "physical", "scale": 1.0});
        let mut p = load(&v).unwrap();
        let want = ((0.3f32 as f64).tanh() * 2.0) as f32 as f64; // the env hands float32
        assert!((p.act(&[0.0, 0.0, 0.3, 0.0]) - want).abs() < 1e-12);
    }

    #[test]
    fn gsde_sac_clamps_the_mean_before_the_squash() {
        let mut v = good();
        v["normalization"] = serde_json::Value::Null;
        v["layers"] = serde_json::json!([{"weight": [[0.0, 0.0, 10.0, 0.0]], "bias": [0.0], "activation": "identity"}]);
        v["action"] = serde_json::json!({"squash": "tanh", "map": "rescale", "low": [-1.0], "high": [1.0], "clip_mean": 0.5});
        let mut p = load(&v).unwrap();
        // 10 * 0.3 = 3 is clamped to 0.5 before the tanh
        let want = (0.5f64.tanh() as f32 as f64) * 12.0;
        assert!((p.act(&[0.0, 0.0, 0.3, 0.0]) - want).abs() < 1e-12);
        for bad in [serde_json::json!("NaN"), serde_json::json!(0.0), serde_json::json!(-1.0)] {
            v["action"]["clip_mean"] = bad;
            assert!(err_of(&v).contains("action.clip_mean: must be"), "{}", err_of(&v));
        }
    }

    #[test]
    fn trig_layout_feeds_cos_and_sin() {
        let mut v = good();
        v["normalization"] = serde_json::Value::Null;
        v["observation"] = serde_json::json!({"kind": "measured", "layout": "trig", "width": 5, "bound": [1.0, 10.0, 1.0, 1.0, 50.0], "command_limit": 12.0});
        v["layers"] = serde_json::json!([{"weight": [[0.0, 0.0, 0.25, 0.5, 0.0]], "bias": [0.0], "activation": "identity"}]);
        let mut p = load(&v).unwrap();
        let th: f64 = 3.0;
        let want = ((0.25 * th.cos() as f32 as f64) + 0.5 * (th.sin() as f32 as f64)) * 12.0;
        assert!((p.act(&[0.0, 0.0, th, 0.0]) - want).abs() < 1e-6);
    }

    #[test]
    fn wrong_shapes_name_the_field() {
        let mut v = good();
        v["layers"][1]["weight"] = serde_json::json!([[1.0, 2.0]]);
        assert!(err_of(&v).contains("layers[1].weight[0]: expected 3 columns"), "{}", err_of(&v));
        let mut v = good();
        v["layers"][0]["bias"] = serde_json::json!([0.0]);
        assert!(err_of(&v).contains("layers[0].bias: expected 3 entries, got 1"), "{}", err_of(&v));
        let mut v = good();
        v["normalization"]["mean"] = serde_json::json!([0.0, 0.0]);
        assert!(err_of(&v).contains("normalization.mean: expected 4 entries"), "{}", err_of(&v));
        let mut v = good();
        v["observation"]["width"] = serde_json::json!(5);
        assert!(err_of(&v).contains("observation.width"), "{}", err_of(&v));
        let mut v = good();
        v["layers"][1]["weight"] = serde_json::json!([[1.0, -2.0, 0.5], [1.0, 1.0, 1.0]]);
        v["layers"][1]["bias"] = serde_json::json!([0.0, 0.0]);
        assert!(err_of(&v).contains("the last layer must have 1 output"), "{}", err_of(&v));
        let mut v = good();
        v["layers"] = serde_json::json!([]);
        assert!(err_of(&v).contains("layers: must hold at least one layer"), "{}", err_of(&v));
    }

    #[test]
    fn non_finite_numbers_name_the_field() {
        // What Python's json.dumps writes for a NaN weight.
        let text = good().to_string().replacen("0.5,0.2]", "NaN,0.2]", 1);
        let e = MlpPolicy::from_json(&text, "t", &model()).err().unwrap();
        assert!(matches!(&e, Error::Config { field, .. } if field == "layers[0].weight[1][2]"), "{e:?}");
        assert!(e.to_string().contains("layers[0].weight[1][2]: must be a finite number, got NaN"), "{e}");
        let text = good().to_string().replace("\"epsilon\":1e-8", "\"epsilon\":Infinity");
        let e = MlpPolicy::from_json(&text, "t", &model()).err().unwrap().to_string();
        assert!(e.contains("normalization.epsilon: must be a finite number, got inf"), "{e}");
        let text = good().to_string().replace("\"scale\":12.0", "\"scale\":-Infinity");
        let e = MlpPolicy::from_json(&text, "t", &model()).err().unwrap().to_string();
        assert!(e.contains("command.scale: must be a finite number in (0, 12] (A or V: the rig profile's amplifier limit), got -inf"), "{e}");
        // A NaN inside a string is text, not a number.
        let mut v = good();
        v["source"] = serde_json::json!({"note": "NaN Infinity \"NaN\""});
        assert!(load(&v).is_ok());
    }

    #[test]
    fn bad_values_and_versions_are_errors() {
        let mut v = good();
        v["version"] = serde_json::json!(2);
        assert!(err_of(&v).contains("version: this build reads version 1, the file is version 2"), "{}", err_of(&v));
        let mut v = good();
        v["format"] = serde_json::json!("onnx");
        assert!(err_of(&v).contains("format: expected"), "{}", err_of(&v));
        let mut v = good();
        v["normalization"]["var"][1] = serde_json::json!(-1.0);
        assert!(err_of(&v).contains("normalization.var[1]: must be >= 0"), "{}", err_of(&v));
        let mut v = good();
        v["layers"][0]["activation"] = serde_json::json!("gelu");
        assert!(err_of(&v).contains("layers[0].activation: must be one of"), "{}", err_of(&v));
        let mut v = good();
        v["action"]["low"] = serde_json::json!([1.0]);
        assert!(err_of(&v).contains("low < high"), "{}", err_of(&v));
        let mut v = good();
        v["observation"]["kind"] = serde_json::json!("history");
        assert!(err_of(&v).contains("observation.history_length: required"), "{}", err_of(&v));
        v["observation"]["history_length"] = serde_json::json!(0);
        assert!(err_of(&v).contains("observation.history_length: must be an int in [1, 1000], got 0"), "{}", err_of(&v));
        v["observation"]["history_length"] = serde_json::json!(3);
        assert!(err_of(&v).contains("observation.width: kind \"history\" in layout \"raw\" has 15 entries, got 4"), "{}", err_of(&v));
        let mut v = good();
        v["observation"]["history_length"] = serde_json::json!(3);
        assert!(err_of(&v).contains("observation.history_length: only for kind \"history\""), "{}", err_of(&v));
        let mut v = good();
        v["observation"]["command_limit"] = serde_json::json!(0.0);
        assert!(err_of(&v).contains("observation.command_limit: must be a finite number in (0, 12]"), "{}", err_of(&v));
        let mut v = good();
        v["observation"]["kind"] = serde_json::json!("state");
        assert!(err_of(&v).contains("observation.kind: \"state\""), "{}", err_of(&v));
        let mut v = good();
        v["surprise"] = serde_json::json!(1);
        assert!(err_of(&v).contains("unknown field `surprise`"), "{}", err_of(&v));
        let e = MlpPolicy::from_json("{not json", "t", &model()).err().unwrap();
        assert!(matches!(e, Error::Policy(_)) && e.to_string().contains("not a JSON policy file"), "{e:?}");
        let e = MlpPolicy::from_path(Path::new("/nonexistent/p.json"), &model()).err().unwrap();
        assert!(matches!(e, Error::Io { .. }), "{e:?}");
        assert!(e.to_string().contains("cannot read policy file /nonexistent/p.json"), "{e}");
    }

    /// A history of 2: `[r_new, r_old, u_prev / limit, u_before / limit]`, fed
    /// from the run's readings and the policy's own commands, restarted by reset.
    #[test]
    fn history_observation_is_fed_the_readings_and_the_commands_sent() {
        let mut v = good();
        v["normalization"] = serde_json::Value::Null;
        v["observation"]["kind"] = serde_json::json!("history");
        v["observation"]["history_length"] = serde_json::json!(2);
        v["observation"]["width"] = serde_json::json!(10);
        // The command is 0.5 * theta (newest reading), in normalised units.
        let mut w = vec![0.0; 10];
        w[2] = 0.5;
        v["layers"] = serde_json::json!([{"weight": [w], "bias": [0.0], "activation": "identity"}]);
        let mut p = load(&v).unwrap();
        p.reset();
        let r0 = [0.01, 0.0, 0.2, 0.0];
        let u0 = p.act(&r0);
        assert_eq!(u0, (0.2f32 as f64 * 0.5) as f32 as f64 * 12.0);
        let f = |x: f64| x as f32;
        assert_eq!(p.last_observation(), &[f(0.01), 0.0, f(0.2), 0.0, f(0.01), 0.0, f(0.2), 0.0, 0.0, 0.0]);
        // theta beyond pi: wrapped (4 rad is 4 - 2 pi); theta_dot beyond its bound: clipped
        let r1 = [0.02, 0.1, 4.0, -60.0];
        p.act(&r1);
        let wrapped = f(4.0 - 2.0 * std::f64::consts::PI);
        assert_eq!(p.last_observation(), &[f(0.02), f(0.1), wrapped, -50.0, f(0.01), 0.0, f(0.2), 0.0, f(u0 / 12.0), 0.0]);
        p.reset();
        p.act(&r1);
        assert_eq!(&p.last_observation()[8..], &[0.0, 0.0], "a reset starts the commands afresh");
    }

    #[test]
    fn estimate_observation_runs_and_stays_finite() {
        let mut v = good();
        v["observation"]["kind"] = serde_json::json!("estimate");
        let mut p = load(&v).unwrap();
        p.reset();
        for k in 0..400 {
            let t = k as f64 * 0.005;
            let u = p.act(&[0.01 * t.sin(), 0.01 * t.cos(), 0.05 * (2.0 * t).sin(), 0.1 * (2.0 * t).cos()]);
            assert!(u.is_finite() && u.abs() <= 12.0);
        }
        assert!(p.last_observation().iter().all(|x| x.is_finite()));
    }

    #[test]
    fn actuation_must_match_the_rig() {
        let p = load(&good()).unwrap();
        let mut prof = env_core::Profile::report_rig();
        assert!(p.check_model(&Model::from_profile(&prof).unwrap()).is_ok());
        prof.actuation = env_core::Actuation::Voltage;
        let e = p.check_model(&Model::from_profile(&prof).unwrap()).err().unwrap().to_string();
        assert!(e.contains("trained for the current drive") && e.contains("voltage mode"), "{e}");
    }
}
