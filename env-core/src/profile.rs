//! Rig profiles: the rig's constants, which effects are on, and their values.
//!
//! A profile is a TOML file (see `env-core/profiles/`). Every number has a
//! [`ParamSpec`] that gives its default and range, so a file lists only what
//! it sets, and any bad value, unknown key or unknown effect is reported with
//! the dotted path of the field.

use std::collections::BTreeMap;

use crate::effects::{kinds, Effect, EffectId, CATALOG};
use crate::error::ConfigError;
use crate::params::{find, ParamSpec, RigConstants, RIG_PARAMS};

/// How the command reaches the cart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Actuation {
    /// Amplifier in current mode: command in A.
    Current,
    /// Amplifier in voltage mode: command in V.
    Voltage,
    /// An ideal force on the cart in N, with no motor: for analysis and design.
    Force,
}

impl Actuation {
    pub fn parse(field: &str, s: &str) -> Result<Self, ConfigError> {
        match s {
            "current" => Ok(Actuation::Current),
            "voltage" => Ok(Actuation::Voltage),
            "force" => Ok(Actuation::Force),
            _ => Err(ConfigError::new(
                field,
                format!("must be one of \"current\", \"voltage\", \"force\", got {s:?}"),
            )),
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Actuation::Current => "current",
            Actuation::Voltage => "voltage",
            Actuation::Force => "force",
        }
    }

    /// Unit of the command.
    pub fn unit(self) -> &'static str {
        match self {
            Actuation::Current => "A",
            Actuation::Voltage => "V",
            Actuation::Force => "N",
        }
    }
}

/// One effect's switch and parameter values (in the order of its specs).
#[derive(Debug, Clone, PartialEq)]
pub struct EffectSetting {
    pub on: bool,
    pub values: Vec<f64>,
}

/// A uniform range a parameter is drawn from at each episode's reset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RandomRange {
    pub low: f64,
    pub high: f64,
}

/// One factor, drawn at each episode's reset, that multiplies several
/// parameters together.
///
/// Why: some quantities vary jointly on a real rig (the rail's friction
/// levels all rise with belt tension and fall with fresh lubricant), and
/// their order must survive the draw (breakaway >= Coulomb), which
/// independent ranges cannot keep once they are wide.
#[derive(Debug, Clone, PartialEq)]
pub struct ScaleGroup {
    /// Range of the factor, drawn uniformly (dimensionless, > 0).
    pub low: f64,
    pub high: f64,
    /// Dotted parameter paths the factor multiplies (their profile values).
    pub paths: Vec<String>,
}

/// Largest factor a scale group may draw: a rig 10x off its profile is not
/// a variation of it.
pub const MAX_SCALE_FACTOR: f64 = 10.0;

/// A complete rig description.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    pub name: String,
    pub description: String,
    pub actuation: Actuation,
    /// Values of [`RIG_PARAMS`], in table order.
    pub rig: Vec<f64>,
    /// One setting per catalog entry, in catalog order.
    pub effects: Vec<EffectSetting>,
    /// Domain randomization: dotted parameter path -> range.
    pub randomize: BTreeMap<String, RandomRange>,
    /// Domain randomization: group name -> one factor on several parameters
    /// (`[randomize.scale.NAME]`), drawn after the ranges.
    pub randomize_scales: BTreeMap<String, ScaleGroup>,
}

/// The report's rig, consistent with its experiment (the default).
pub const REPORT_RIG_TOML: &str = include_str!("../profiles/report-rig.toml");
/// The report's values exactly as published.
pub const REPORT_IDENTIFIED_TOML: &str = include_str!("../profiles/report-identified.toml");

/// Names of the profiles shipped with the crate.
pub const BUILTIN_PROFILES: &[&str] = &["report-rig", "report-identified"];

impl Profile {
    /// Every effect off, every value the report's: the ideal rigid-body model.
    pub fn ideal(actuation: Actuation) -> Self {
        Profile {
            name: "ideal".into(),
            description: "rigid body only: every catalog effect off".into(),
            actuation,
            rig: RIG_PARAMS.iter().map(|s| s.default).collect(),
            effects: CATALOG
                .iter()
                .map(|e| EffectSetting { on: false, values: e.params.iter().map(|p| p.default).collect() })
                .collect(),
            randomize: BTreeMap::new(),
            randomize_scales: BTreeMap::new(),
        }
    }

    /// A shipped profile by name (`report-rig`, `report-identified`).
    pub fn builtin(name: &str) -> Result<Self, ConfigError> {
        match name {
            "report-rig" => Profile::from_toml_str(REPORT_RIG_TOML),
            "report-identified" => Profile::from_toml_str(REPORT_IDENTIFIED_TOML),
            _ => Err(ConfigError::new(
                "profile",
                format!("unknown built-in profile {name:?}; allowed: {}", BUILTIN_PROFILES.join(", ")),
            )),
        }
    }

    /// The default profile: `report-rig`.
    pub fn report_rig() -> Self {
        Profile::builtin("report-rig").expect("shipped profile is valid")
    }

    /// A profile by name or by path: the one rule of every entry point
    /// (the envs' `profile=` and `observer_profile=`, `cartpend ... --profile`,
    /// `cartpend-rig deploy --profile`, `cartpend-sysid --model`).
    ///
    /// - An argument that ends in `.toml` or holds a path separator (`/`,
    ///   and `\` on Windows) is a path: that file is read.
    /// - Any other argument is the name of a built-in profile
    ///   ([`BUILTIN_PROFILES`]).
    ///
    /// Why this rule: it reads the argument only, so the same words name the
    /// same profile in every directory (a test for the file's existence made
    /// `report-rig` mean a stray file of that name; a built-in name that
    /// won made a file unreachable). Where the disk could still mislead, it
    /// refuses: a name that is not built in but is a file here (`myrig`) is
    /// refused with the path to write instead (`./myrig`), and a built-in
    /// name that is also a file here, as ambiguous.
    pub fn load(arg: &str) -> Result<Self, ConfigError> {
        let is_path = arg.ends_with(".toml") || arg.contains('/') || (cfg!(windows) && arg.contains('\\'));
        if is_path {
            return Profile::from_path(std::path::Path::new(arg));
        }
        let here = std::path::Path::new(arg).is_file();
        if BUILTIN_PROFILES.contains(&arg) {
            if here {
                return Err(ConfigError::new(
                    "profile",
                    format!("{arg:?} is both a built-in profile and a file in the working directory: write ./{arg} for the file, or run elsewhere for the built-in"),
                ));
            }
            return Profile::builtin(arg);
        }
        let hint = if here { format!("; a file {arg:?} is here: write ./{arg} to read it") } else { String::new() };
        Err(ConfigError::new(
            "profile",
            format!(
                "{arg:?} is not a built-in profile ({}) nor a path (a path ends in .toml or holds a /){hint}",
                BUILTIN_PROFILES.join(", ")
            ),
        ))
    }

    /// Reads a profile from a file path.
    pub fn from_path(path: &std::path::Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::new("profile", format!("cannot read {}: {e}", path.display())))?;
        Profile::from_toml_str(&text)
    }

    /// Parses and validates a profile; unknown keys are errors.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let table: toml::Table =
            text.parse().map_err(|e: toml::de::Error| ConfigError::new("profile", format!("not valid TOML: {e}")))?;
        Profile::from_table(&table)
    }

    /// Builds a profile from an already parsed TOML table: what it does not
    /// list is the report's value, and the effects it does not list are off.
    pub fn from_table(table: &toml::Table) -> Result<Self, ConfigError> {
        let mut p = Profile::ideal(Actuation::Current);
        p.name = "custom".into();
        p.description.clear();
        let mut rest = table.clone();
        for key in ["name", "description"] {
            if let Some(value) = rest.remove(key) {
                let text = expect_str(key, &value)?.to_string();
                if key == "name" { p.name = text } else { p.description = text }
            }
        }
        p.overlay_keys(&rest, "name, description, actuation, rig, effects, randomize")?;
        Ok(p)
    }

    /// This profile with a table's values set on top (`actuation`, `rig`,
    /// `effects`, `randomize`, shaped as in a profile file): what the table
    /// does not list stays as it is. The `{"base": NAME, ...}` form of the
    /// envs' `profile` keyword.
    pub fn overlay(mut self, table: &toml::Table) -> Result<Self, ConfigError> {
        self.overlay_keys(table, "base, actuation, rig, effects, randomize")?;
        Ok(self)
    }

    /// Reads `actuation`, `rig` and `effects`, checks across fields, then
    /// reads `randomize` (whose ranges are checked against the values just
    /// read), whatever the table's key order; any other key is an error
    /// that lists `allowed`.
    fn overlay_keys(&mut self, table: &toml::Table, allowed: &str) -> Result<(), ConfigError> {
        if let Some(key) = table.keys().find(|k| !["actuation", "rig", "effects", "randomize"].contains(&k.as_str())) {
            return Err(ConfigError::new(key, format!("unknown key; allowed: {allowed}")));
        }
        if let Some(v) = table.get("actuation") {
            self.actuation = Actuation::parse("actuation", expect_str("actuation", v)?)?;
        }
        if let Some(v) = table.get("rig") {
            self.read_rig(expect_table("rig", v)?)?;
        }
        if let Some(v) = table.get("effects") {
            self.read_effects(expect_table("effects", v)?)?;
        }
        self.validate()?;
        if let Some(v) = table.get("randomize") {
            self.read_randomize(expect_table("randomize", v)?)?;
        }
        Ok(())
    }

    fn read_rig(&mut self, t: &toml::Table) -> Result<(), ConfigError> {
        for (key, value) in t {
            let field = format!("rig.{key}");
            let (i, spec) = find(RIG_PARAMS, key).ok_or_else(|| unknown_param(&field, RIG_PARAMS))?;
            self.rig[i] = spec.check(&field, expect_num(&field, value)?)?;
        }
        Ok(())
    }

    fn read_effects(&mut self, t: &toml::Table) -> Result<(), ConfigError> {
        for (name, value) in t {
            let field = format!("effects.{name}");
            let id = EffectId::from_name(name).ok_or_else(|| {
                ConfigError::new(&field, format!("unknown effect; allowed: {}", crate::effects::effect_names().join(", ")))
            })?;
            let specs = id.spec().params;
            for (key, v) in expect_table(&field, value)? {
                let pfield = format!("{field}.{key}");
                if key == "on" {
                    self.effects[id as usize].on = v
                        .as_bool()
                        .ok_or_else(|| ConfigError::new(&pfield, "must be true or false"))?;
                    continue;
                }
                if key == "reason" {
                    expect_str(&pfield, v)?;
                    continue;
                }
                let (i, spec) = find(specs, key).ok_or_else(|| {
                    let mut names: Vec<&str> = vec!["on", "reason"];
                    names.extend(specs.iter().map(|s| s.key));
                    ConfigError::new(&pfield, format!("unknown key; allowed: {}", names.join(", ")))
                })?;
                self.effects[id as usize].values[i] = spec.check(&pfield, expect_num(&pfield, v)?)?;
            }
        }
        Ok(())
    }

    fn read_randomize(&mut self, t: &toml::Table) -> Result<(), ConfigError> {
        for (path, value) in t {
            if path == "scale" {
                self.read_scales(expect_table("randomize.scale", value)?)?;
                continue;
            }
            let field = format!("randomize.{path}");
            let arr = value
                .as_array()
                .filter(|a| a.len() == 2)
                .ok_or_else(|| ConfigError::new(&field, "must be a [low, high] pair"))?;
            let low = expect_num(&field, &arr[0])?;
            let high = expect_num(&field, &arr[1])?;
            self.set_randomize(path, low, high)?;
        }
        Ok(())
    }

    /// Reads `[randomize.scale.NAME]` tables: `factor = [low, high]`, `paths = [...]`.
    fn read_scales(&mut self, t: &toml::Table) -> Result<(), ConfigError> {
        for (name, value) in t {
            let field = format!("randomize.scale.{name}");
            let g = expect_table(&field, value)?;
            if let Some(k) = g.keys().find(|k| *k != "factor" && *k != "paths") {
                return Err(ConfigError::new(format!("{field}.{k}"), "unknown key; allowed: factor, paths"));
            }
            let ffield = format!("{field}.factor");
            let arr = g
                .get("factor")
                .and_then(|v| v.as_array())
                .filter(|a| a.len() == 2)
                .ok_or_else(|| ConfigError::new(&ffield, "must be a [low, high] pair"))?;
            let (low, high) = (expect_num(&ffield, &arr[0])?, expect_num(&ffield, &arr[1])?);
            let pfield = format!("{field}.paths");
            let paths = g
                .get("paths")
                .and_then(|v| v.as_array())
                .ok_or_else(|| ConfigError::new(&pfield, "must be a list of dotted parameter paths"))?
                .iter()
                .map(|v| v.as_str().map(str::to_string).ok_or_else(|| ConfigError::new(&pfield, "must be a list of strings")))
                .collect::<Result<Vec<_>, _>>()?;
            self.set_randomize_scale(name, low, high, &paths)?;
        }
        Ok(())
    }

    /// Adds a scale group: one factor in [low, high], drawn at each reset,
    /// multiplies the profile values of every parameter in `paths`.
    ///
    /// Each path must be a real-valued parameter that no range and no other
    /// group randomizes already, and both ends of the factor must keep it in
    /// its spec's range.
    pub fn set_randomize_scale(&mut self, name: &str, low: f64, high: f64, paths: &[String]) -> Result<(), ConfigError> {
        let field = format!("randomize.scale.{name}");
        if name.is_empty() || name.contains('.') {
            return Err(ConfigError::new("randomize.scale", format!("group name must be non-empty and without dots, got {name:?}")));
        }
        let ffield = format!("{field}.factor");
        for v in [low, high] {
            if !(v.is_finite() && v > 0.0 && v <= MAX_SCALE_FACTOR) {
                return Err(ConfigError::new(&ffield, format!("must be in (0, {MAX_SCALE_FACTOR}], got {v}")));
            }
        }
        if low > high {
            return Err(ConfigError::new(&ffield, format!("low {low} must not exceed high {high}")));
        }
        if paths.is_empty() {
            return Err(ConfigError::new(format!("{field}.paths"), "must name at least one parameter"));
        }
        for path in paths {
            let pfield = format!("{field}.paths[{path:?}]");
            let spec = self.spec_of(path).map_err(|e| ConfigError::new(&pfield, e.message))?;
            if spec.integer {
                return Err(ConfigError::new(&pfield, "is a whole count; a factor cannot scale it"));
            }
            if self.randomize.contains_key(path) {
                return Err(ConfigError::new(&pfield, "already has its own [randomize] range"));
            }
            if let Some((other, _)) = self.randomize_scales.iter().find(|(n, g)| n.as_str() != name && g.paths.contains(path)) {
                return Err(ConfigError::new(&pfield, format!("already scaled by group {other:?}")));
            }
            let base = self.get(path)?;
            spec.check(&format!("{pfield} x {low}"), base * low)?;
            spec.check(&format!("{pfield} x {high}"), base * high)?;
        }
        self.randomize_scales.insert(name.to_string(), ScaleGroup { low, high, paths: paths.to_vec() });
        Ok(())
    }

    /// Whether any parameter is drawn at reset (ranges or scale groups).
    pub fn is_randomized(&self) -> bool {
        !self.randomize.is_empty() || !self.randomize_scales.is_empty()
    }

    /// Adds a domain-randomization range for the parameter at `path`.
    pub fn set_randomize(&mut self, path: &str, low: f64, high: f64) -> Result<(), ConfigError> {
        let field = format!("randomize.{path}");
        let spec = self.spec_of(path).map_err(|e| ConfigError::new(&field, e.message))?;
        if let Some((group, _)) = self.randomize_scales.iter().find(|(_, g)| g.paths.iter().any(|p| p == path)) {
            return Err(ConfigError::new(&field, format!("already scaled by group {group:?} (randomize.scale)")));
        }
        spec.check(&format!("{field}[0]"), low)?;
        spec.check(&format!("{field}[1]"), high)?;
        if low > high {
            return Err(ConfigError::new(&field, format!("low {low} must not exceed high {high}")));
        }
        self.randomize.insert(path.to_string(), RandomRange { low, high });
        Ok(())
    }

    /// Cross-field checks that no single range can express.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let coulomb = self.values::<kinds::Coulomb>().coulomb_n;
        let breakaway = self.values::<kinds::Stiction>().breakaway_n;
        if self.is_on(EffectId::Stiction) && self.is_on(EffectId::Coulomb) && breakaway < coulomb {
            return Err(ConfigError::new(
                "effects.stiction.breakaway_n",
                format!("must be >= effects.coulomb.coulomb_n ({coulomb} N), got {breakaway} N"),
            ));
        }
        Ok(())
    }

    /// Is the effect switched on?
    pub fn is_on(&self, id: EffectId) -> bool {
        self.effects[id as usize].on
    }

    /// Switches an effect on or off.
    pub fn set_on(&mut self, id: EffectId, on: bool) {
        self.effects[id as usize].on = on;
    }

    /// The typed parameters of effect `E`: its values while it is on, its
    /// neutral values (the effect absent) while it is off.
    pub fn params<E: Effect>(&self) -> E::Params {
        if self.is_on(E::ID) {
            self.values::<E>()
        } else {
            E::NEUTRAL
        }
    }

    /// The typed parameters of effect `E` as set, whether it is on or not.
    pub fn values<E: Effect>(&self) -> E::Params {
        E::from_values(&self.effects[E::ID as usize].values)
    }

    /// An effect parameter's value by name (whether the effect is on or not),
    /// for dotted paths from files and users; code uses [`Profile::params`].
    pub fn value(&self, id: EffectId, key: &str) -> f64 {
        let (i, _) = find(id.spec().params, key).unwrap_or_else(|| panic!("{} has no parameter {key}", id.name()));
        self.effects[id as usize].values[i]
    }

    /// The rig constants, typed: what code reads (`p.rig_constants().gear_ratio`).
    pub fn rig_constants(&self) -> RigConstants {
        RigConstants::from_values(&self.rig)
    }

    /// A rig constant's value by name, for dotted paths from files and
    /// users; code uses [`Profile::rig_constants`].
    pub fn rig(&self, key: &str) -> f64 {
        let (i, _) = find(RIG_PARAMS, key).unwrap_or_else(|| panic!("no rig parameter {key}"));
        self.rig[i]
    }

    /// The spec of a dotted path: `rig.KEY` or `effects.EFFECT.KEY`.
    pub fn spec_of(&self, path: &str) -> Result<&'static ParamSpec, ConfigError> {
        let parts: Vec<&str> = path.split('.').collect();
        match parts.as_slice() {
            ["rig", key] => find(RIG_PARAMS, key).map(|(_, s)| s).ok_or_else(|| unknown_param(path, RIG_PARAMS)),
            ["effects", name, key] => {
                let id = EffectId::from_name(name)
                    .ok_or_else(|| ConfigError::new(path, format!("unknown effect {name:?}")))?;
                find(id.spec().params, key).map(|(_, s)| s).ok_or_else(|| unknown_param(path, id.spec().params))
            }
            _ => Err(ConfigError::new(path, "must be rig.KEY or effects.EFFECT.KEY")),
        }
    }

    /// Sets the parameter at a dotted path, checking its range.
    pub fn set(&mut self, path: &str, value: f64) -> Result<(), ConfigError> {
        let spec = self.spec_of(path)?;
        let v = spec.check(path, value)?;
        let parts: Vec<&str> = path.split('.').collect();
        match parts.as_slice() {
            ["rig", key] => self.rig[find(RIG_PARAMS, key).unwrap().0] = v,
            ["effects", name, key] => {
                let id = EffectId::from_name(name).unwrap();
                let i = find(id.spec().params, key).unwrap().0;
                self.effects[id as usize].values[i] = v;
            }
            _ => unreachable!("spec_of accepted the path"),
        }
        Ok(())
    }

    /// Reads the parameter at a dotted path.
    pub fn get(&self, path: &str) -> Result<f64, ConfigError> {
        self.spec_of(path)?;
        let parts: Vec<&str> = path.split('.').collect();
        Ok(match parts.as_slice() {
            ["rig", key] => self.rig(key),
            ["effects", name, key] => self.value(EffectId::from_name(name).unwrap(), key),
            _ => unreachable!(),
        })
    }

    /// Names of the effects that are on, in catalog order.
    pub fn effects_on(&self) -> Vec<&'static str> {
        EffectId::ALL.iter().filter(|e| self.is_on(**e)).map(|e| e.name()).collect()
    }

    /// Writes the profile as TOML that [`Profile::from_toml_str`] reads back.
    pub fn to_toml_string(&self) -> String {
        let mut out = String::new();
        out.push_str(&format!("name = {:?}\n", self.name));
        out.push_str(&format!("description = {:?}\n", self.description));
        out.push_str(&format!("actuation = {:?}\n\n[rig]\n", self.actuation.as_str()));
        for (spec, v) in RIG_PARAMS.iter().zip(&self.rig) {
            out.push_str(&format!("{} = {}\n", spec.key, fmt_num(*v)));
        }
        for (id, set) in EffectId::ALL.iter().zip(&self.effects) {
            out.push_str(&format!("\n[effects.{}]\non = {}\n", id.name(), set.on));
            for (spec, v) in id.spec().params.iter().zip(&set.values) {
                out.push_str(&format!("{} = {}\n", spec.key, fmt_num(*v)));
            }
        }
        if !self.randomize.is_empty() {
            out.push_str("\n[randomize]\n");
            for (k, r) in &self.randomize {
                out.push_str(&format!("{k:?} = [{}, {}]\n", fmt_num(r.low), fmt_num(r.high)));
            }
        }
        for (name, g) in &self.randomize_scales {
            out.push_str(&format!("\n[randomize.scale.{name}]\nfactor = [{}, {}]\npaths = {:?}\n", fmt_num(g.low), fmt_num(g.high), g.paths));
        }
        out
    }
}

/// Formats a float so that TOML reads it back as a float, exactly.
fn fmt_num(v: f64) -> String {
    let s = format!("{v:?}");
    if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        format!("{s}.0")
    }
}

fn unknown_param(field: &str, specs: &[ParamSpec]) -> ConfigError {
    let names: Vec<&str> = specs.iter().map(|s| s.key).collect();
    ConfigError::new(field, format!("unknown parameter; allowed: {}", names.join(", ")))
}

fn expect_str<'a>(field: &str, v: &'a toml::Value) -> Result<&'a str, ConfigError> {
    v.as_str().ok_or_else(|| ConfigError::new(field, "must be a string"))
}

fn expect_table<'a>(field: &str, v: &'a toml::Value) -> Result<&'a toml::Table, ConfigError> {
    v.as_table().ok_or_else(|| ConfigError::new(field, "must be a table"))
}

fn expect_num(field: &str, v: &toml::Value) -> Result<f64, ConfigError> {
    match v {
        toml::Value::Float(f) => Ok(*f),
        toml::Value::Integer(i) => Ok(*i as f64),
        _ => Err(ConfigError::new(field, "must be a number")),
    }
}
