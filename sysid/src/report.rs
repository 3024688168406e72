//! Writing a diagnosis: `summary.json`, `profile.toml`, `report.md` and the plots.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use env_core::Profile;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::experiment::{floor_gap, gap, ChannelGap, Experiment, Gap};
use crate::lookalike::Ambiguity;
use crate::plots;
use crate::regions::{localize, region_masks, window_masks, RegionRow};
use crate::round::RoundRecord;
use crate::segment::replay_model;
use crate::select::{NamedEffect, Outcome};
use crate::resolution::BelowResolution;
use crate::seen::SeenNotNamed;
use crate::sensitivity::Unidentifiable;
use crate::workflow::Diagnosis;

/// Seconds per window in the time localization table.
pub const WINDOW_S: f64 = 5.0;

#[derive(Debug, Clone, Serialize)]
pub struct Skipped {
    pub name: String,
    pub reason: String,
}

/// The machine-readable result (`summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub data: String,
    pub model: String,
    pub replay: String,
    pub samples: usize,
    pub named_effects: Vec<NamedEffect>,
    /// Per channel: RMS residual (channel unit) and RMS over the measured spread.
    pub gap_before: BTreeMap<String, ChannelGap>,
    pub gap_after: BTreeMap<String, ChannelGap>,
    /// RMS over channels of the normalized gaps.
    pub gap_total_before: f64,
    pub gap_total_after: f64,
    pub calibrated: BTreeMap<String, f64>,
    pub skipped: Vec<Skipped>,
    pub rounds: Vec<RoundRecord>,
    pub cost_evaluations: usize,
    pub diagnosis_s: f64,
    /// Look-alike pairs this log could not separate, with the experiment that would.
    pub ambiguous: Vec<Ambiguity>,
    /// Effects not named that this log cannot identify at typical size,
    /// with the experiment that would.
    pub cannot_identify: Vec<Unidentifiable>,
    /// Signed effects not named (an angle offset), with this log's best
    /// estimate and the size from which it would name one.
    pub below_resolution: Vec<BelowResolution>,
    /// Effects the last round fitted, whose fit the data support (the BIC
    /// prefers it), but whose gain is below the naming rule: seen, not named.
    pub seen_not_named: Vec<SeenNotNamed>,
    /// Every change the reader made to the measured data (`--repair`), by row.
    pub repairs: Vec<String>,
    /// Plausibility doubts about the data, by column.
    pub warnings: Vec<String>,
    /// Per channel, the RMS residual that carries no information (sensor
    /// noise, one encoder count): a gap near it is as good as the data allow.
    pub noise_floor: BTreeMap<String, f64>,
    /// Per channel, the gap a model that predicts the data exactly would
    /// leave (RMS and normalized), and its total: the floor the excess is
    /// measured from.
    pub gap_floor: BTreeMap<String, ChannelGap>,
    pub gap_total_floor: f64,
    /// `gap_total_before - gap_total_floor`: what the nominal model misses
    /// beyond the data's noise.
    pub excess_before: f64,
    /// `gap_total_after - gap_total_floor`.
    pub excess_after: f64,
    /// The share of the excess the named effects closed, `1 - after /
    /// before`; `None` where the excess before is within [`EXCESS_NOISE`]
    /// of the floor (the nominal already matches: nothing to close).
    pub excess_closed: Option<f64>,
    /// The naming rule and the rule on the excess, in words.
    pub rule: String,
}

/// An excess below this share of the floor is noise: the nominal model
/// matches the data as far as they show.
pub const EXCESS_NOISE: f64 = 0.1;

/// The rule, as `report.md` and `summary.json` state it.
pub fn rule_text(min_gain: f64) -> String {
    format!(
        "an effect is named when, added and fitted, it lowers the held-out RMS residual by at least {:.0} % and the information criterion (BIC) prefers it; \
         the diagnosis has found what the model was missing when the named effects close at least half the excess over the floor \
         (excess after <= excess before / 2). The gap itself need not halve: where the floor is most of the gap (closed-loop logs, whose angle noise \
         is most of any model's gap) it cannot, even with the right effect at the right value",
        100.0 * min_gain
    )
}

/// The gaps of a diagnosis: before, after, and the floor.
struct Gaps<'a> {
    before: &'a Gap,
    after: &'a Gap,
    floor: &'a Gap,
}

fn gap_map(g: &Gap) -> BTreeMap<String, ChannelGap> {
    g.channels.iter().cloned().collect()
}

fn summary(data: &str, model: &str, replay: &str, samples: usize, g: &Gaps, o: &Outcome, secs: f64) -> Summary {
    let (before, after) = (g.before, g.after);
    let floor = g.floor.total();
    let (excess_before, excess_after) = (before.total() - floor, after.total() - floor);
    let excess_closed = (excess_before > EXCESS_NOISE * floor && excess_before > 0.0).then(|| 1.0 - excess_after / excess_before);
    Summary {
        data: data.into(),
        model: model.into(),
        replay: replay.into(),
        samples,
        named_effects: o.named.clone(),
        gap_before: gap_map(before),
        gap_after: gap_map(after),
        gap_total_before: before.total(),
        gap_total_after: after.total(),
        calibrated: o.calibrated.clone(),
        skipped: o.skipped.iter().map(|(n, r)| Skipped { name: n.clone(), reason: r.clone() }).collect(),
        rounds: o.rounds.clone(),
        cost_evaluations: o.evaluations,
        diagnosis_s: secs,
        ambiguous: o.ambiguous.clone(),
        cannot_identify: o.unidentifiable.clone(),
        below_resolution: o.below_resolution.clone(),
        seen_not_named: o.seen_not_named.clone(),
        repairs: vec![],
        warnings: vec![],
        noise_floor: BTreeMap::new(),
        gap_floor: gap_map(g.floor),
        gap_total_floor: floor,
        excess_before,
        excess_after,
        excess_closed,
        rule: rule_text(o.min_gain),
    }
}

/// Writes `text` to `path`, an error naming the file.
fn write_file(path: &Path, text: impl AsRef<[u8]>) -> Result<()> {
    std::fs::write(path, text).map_err(Error::output(format!("write {}", path.display())))
}

fn write_common(dir: &Path, s: &Summary, profile: &Profile) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(Error::output(format!("create {}", dir.display())))?;
    let json = serde_json::to_string_pretty(s).map_err(Error::output("summary.json"))?;
    write_file(&dir.join("summary.json"), json + "\n")?;
    write_file(&dir.join("profile.toml"), profile.to_toml_string())
}

/// The replay model of a profile, or an error naming which profile failed.
fn model_of(p: &Profile, which: &str) -> Result<env_core::Model> {
    replay_model(p).ok_or_else(|| Error::Config(env_core::ConfigError::new("profile", format!("the {which} profile does not compile"))))
}

/// Writes everything for a diagnosed log; returns the summary.
pub fn write_time_series(dir: &Path, d: &Diagnosis, data: &str, model: &str, secs: f64) -> Result<Summary> {
    let exp = &d.experiment;
    let gaps = Gaps { before: &d.gap_before, after: &d.gap_after, floor: &d.floor };
    let mut s = summary(data, model, &exp.describe(), exp.log.len(), &gaps, &d.outcome, secs);
    s.repairs = exp.log.repairs.clone();
    s.warnings = exp.log.warnings.clone();
    s.noise_floor = exp.channel_names().iter().map(|c| c.to_string()).zip(exp.floors()).collect();
    let mut profile = d.outcome.profile.clone();
    profile.description = format!("{} + identified by sysid from {data}: {}", d.nominal.name, names(&d.outcome.named));
    write_common(dir, &s, &profile)?;
    let mb = model_of(&d.nominal, "nominal")?;
    let ma = model_of(&d.outcome.profile, "identified")?;
    let (pb, rb) = exp.residuals_of(&mb);
    let (pa, ra) = exp.residuals_of(&ma);
    plots::replay(&dir.join("replay.svg"), &exp.log, &pb, &pa)?;
    let regions = localize(&region_masks(&exp.log), &rb, &ra);
    let windows = localize(&window_masks(&exp.log, WINDOW_S), &rb, &ra);
    plots::regions(&dir.join("residual_by_region.svg"), &regions, &["x_m", "theta_rad"])?;
    let mut md = header(&s, &d.nominal.name);
    md.push_str("\n## Where the gap is\n\nRMS residual per region of the measured state and command (x in mm, theta in mrad), before -> after. ");
    md.push_str("A region whose residual is well above the all-samples row is where the model is wrong.\n\n");
    md.push_str(&region_table(&regions));
    md.push_str(&format!("\nBy time window ({WINDOW_S} s):\n\n"));
    md.push_str(&region_table(&windows));
    md.push_str(&tail(&s));
    md.push_str("\n## Plots\n\n- `replay.svg`: measured vs simulated, before and after\n- `residual_by_region.svg`: RMS residual by region, before and after\n");
    write_file(&dir.join("report.md"), md)?;
    Ok(s)
}

/// Writes everything for a static table (Table 2, Table 5); `input` is the
/// table's independent column, for the plot.
pub fn write_static(
    dir: &Path,
    title: &str,
    exp: &dyn Experiment,
    nominal: &Profile,
    o: &Outcome,
    input: &[f64],
    secs: f64,
) -> Result<Summary> {
    let (before, after, floor) = (gap(exp, nominal), gap(exp, &o.profile), floor_gap(exp));
    let gaps = Gaps { before: &before, after: &after, floor: &floor };
    let s = summary(title, &nominal.name, "steady-state predictor", input.len(), &gaps, o, secs);
    write_common(dir, &s, &o.profile)?;
    let measured = &exp.measured()[0];
    let pred = |p: &Profile| -> Vec<f64> {
        let r = exp.residuals(p).map(|r| r[0].clone()).unwrap_or_default();
        measured.iter().zip(&r).map(|(m, e)| m + e).collect()
    };
    let (pb, pa) = (pred(nominal), pred(&o.profile));
    plots::static_fit(&dir.join("fit.svg"), title, input, measured, &pb, &pa)?;
    let mut md = header(&s, &nominal.name);
    md.push_str(&format!("\n## Rows\n\n| input | measured {0} | model before | model after |\n|---:|---:|---:|---:|\n", exp.channel_names()[0]));
    for i in 0..input.len() {
        let _ = writeln!(md, "| {} | {} | {:.4} | {:.4} |", input[i], measured[i], pb[i], pa[i]);
    }
    md.push_str(&tail(&s));
    md.push_str("\n## Plots\n\n- `fit.svg`: measured rows and the model's predictions, before and after\n");
    write_file(&dir.join("report.md"), md)?;
    Ok(s)
}

/// What a reader must know about a named effect: a refit of a value the
/// profile had wrong, a fitted value on its search bound.
fn effect_note(e: &NamedEffect) -> String {
    let mut n = Vec::new();
    if let Some(r) = &e.refit {
        n.push(format!("refit: {r}"));
    }
    if let Some(b) = &e.at_bound {
        n.push(format!("**at its search bound ({b})**: the true value may lie beyond, or it stands in for another effect"));
    }
    n.join("; ")
}

fn names(named: &[NamedEffect]) -> String {
    if named.is_empty() {
        "nothing".into()
    } else {
        named.iter().map(|e| e.name.as_str()).collect::<Vec<_>>().join(", ")
    }
}

fn header(s: &Summary, nominal: &str) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# Sim-vs-real: {}\n", s.data);
    let _ = writeln!(md, "- model: `{}` (profile `{nominal}`)\n- replay: {}\n- samples: {}\n- named effects, in the order found: **{}**", s.model, s.replay, s.samples, names(&s.named_effects));
    let _ = writeln!(md, "- diagnosis time: {:.2} s ({} cost evaluations)\n", s.diagnosis_s, s.cost_evaluations);
    md.push_str(&data_notes(s));
    md.push_str("## Gap per channel (same metric before and after)\n\n| channel | RMS before | RMS after | noise floor | normalized before | normalized after |\n|---|---:|---:|---:|---:|---:|\n");
    for (name, b) in &s.gap_before {
        let a = s.gap_after[name];
        let floor = s.noise_floor.get(name).map_or("-".to_string(), |f| format!("{f:.5}"));
        let _ = writeln!(md, "| {name} | {:.5} | {:.5} | {floor} | {:.4} | {:.4} |", b.rms, a.rms, b.normalized, a.normalized);
    }
    let _ = writeln!(md, "| **total** (RMS of normalized) | | | | {:.4} | {:.4} |", s.gap_total_before, s.gap_total_after);
    md.push_str("\nNormalized: RMS residual over the standard deviation of the measured channel. Noise floor: the residual below which a prediction error carries no weight in the fit (the channel's measured noise, at least one encoder count / two ADC steps).\n");
    md.push_str(&floor_section(s));
    md.push_str("\n## Named effects\n\n| effect | parameters | note |\n|---|---|---|\n");
    for e in &s.named_effects {
        let p: Vec<String> = e.params.iter().map(|(k, v)| format!("{k} = {v:.6}")).collect();
        let _ = writeln!(md, "| {} | {} | {} |", e.name, p.join(", "), effect_note(e));
    }
    for a in &s.ambiguous {
        let _ = writeln!(md, "\n**Ambiguous: `{}` or `{}`** (named: `{}`). {}. To separate them, log {} (`cartpend sysid design --for {},{}` describes and simulates it).", a.effects[0], a.effects[1], a.named, a.why, a.experiment, a.effects[0], a.effects[1]);
    }
    if !s.cannot_identify.is_empty() {
        md.push_str("\n## What this log cannot identify\n\nAdded at its typical size, each of these changes the RMS residual by less than the naming threshold: the log carries too little of its signal to tell it from its absence. Nothing named does not mean it is absent. *Shows from*: the smallest size, in steps of 4x up the search range, that would change the residual by the threshold.\n\n| effect | typical size tried | residual change | shows from | log this to identify it |\n|---|---|---:|---|---|\n");
        for u in &s.cannot_identify {
            let from = u.shows_from.map_or(format!("no size up to {} {} (the search range's top)", u.search_high, u.unit), |v| format!("about {v:.4} {}", u.unit));
            let _ = writeln!(md, "| {} | {} = {} {} | {:+.2} % | {from} | {} |", u.effect, u.param, u.typical, u.unit, 100.0 * u.change, u.experiment);
        }
    }
    md.push_str(&seen_section(&s.seen_not_named));
    md.push_str(&resolution_section(&s.below_resolution));
    if !s.calibrated.is_empty() {
        md.push_str("\nCalibrated rig constants (refitted together with the named effects):\n\n");
        for (k, v) in &s.calibrated {
            let _ = writeln!(md, "- `{k}` = {v:.6}");
        }
    }
    md
}

/// The effects seen and not named, each with its fitted value and gains:
/// supported by the data, short of the rule, so not missed silently.
fn seen_section(seen: &[SeenNotNamed]) -> String {
    if seen.is_empty() {
        return String::new();
    }
    let mut md = String::from("\n## Seen, not named\n\nFitted in the last round, the data support each of these (the information criterion prefers it), but its gain falls short of the naming rule, so it is not in the corrected profile. It may be on the rig: confirm it on a second log, or log the experiment named. *Gain*: the RMS reduction held out (in sample where the in-sample gain is already below the rule).\n\n| effect | fitted | gain | in-sample gain | BIC delta | why not named | log this to identify it |\n|---|---|---:|---:|---:|---|---|\n");
    for e in seen {
        let from = e.refit_from.map_or(String::new(), |f| format!(" (refit from {f})"));
        let bound = e.at_bound.as_ref().map_or(String::new(), |b| format!(", at its search bound ({b})"));
        let which = if e.held_out { "held out" } else { "in sample" };
        let _ = writeln!(
            md,
            "| {} | {} = {:.6} {}{from}{bound} | {:.1} % {which} | {:.1} % | {:.0} | {} | {} |",
            e.effect, e.param, e.value, e.unit, 100.0 * e.gain, 100.0 * e.in_sample_gain, e.bic_delta, e.why, e.experiment
        );
    }
    md
}

/// The signed effects not named, each with the log's estimate and the size
/// it resolves from: a small one is reported, not missed silently.
fn resolution_section(below: &[BelowResolution]) -> String {
    if below.is_empty() {
        return String::new();
    }
    let mut md = String::from("\n## Below what this log resolves\n\nNot named: fitted, each would lower the residual by less than the naming threshold. *Estimate*: this log's best value (the vertex of the cost's parabola through 0 and plus and minus the typical size); *resolves from*: the size, either sign, from which a value would be named. A true value below it is not ruled out.\n\n| effect | estimate | its gain | resolves from | log this to measure it |\n|---|---|---:|---|---|\n");
    for b in below {
        let from = b.resolves_from.map_or("no size (the cost does not rise either side)".to_string(), |v| format!("+-{v:.4} {}", b.unit));
        let _ = writeln!(md, "| {} | {} = {:+.4} {} | {:.2} % | {from} | {} |", b.effect, b.param, b.estimate, b.unit, 100.0 * b.gain, b.experiment);
    }
    md
}

/// The floor, the excess over it before and after, and the rule.
fn floor_section(s: &Summary) -> String {
    let per: Vec<String> = s.gap_floor.iter().map(|(c, g)| format!("{c} {:.5} ({:.4} normalized)", g.rms, g.normalized)).collect();
    let closed = match s.excess_closed {
        Some(k) => format!(": the named effects close {:.0} % of it", 100.0 * k),
        None => format!(" (within {:.0} % of the floor before: the nominal model matches what this log shows)", 100.0 * EXCESS_NOISE),
    };
    format!(
        "\n## Floor and excess\n\nFloor: the gap a model that predicts this rig exactly would leave, **{:.4}** (per channel: {}; x: one encoder count's rounding, count / sqrt 12; theta: the measured angle noise). \
         Excess over it: **{:.4} before, {:.4} after**{closed}.\n\nRule: {}.\n",
        s.gap_total_floor,
        per.join(", "),
        s.excess_before,
        s.excess_after,
        s.rule
    )
}

/// The data section: repairs made and plausibility warnings, if any.
fn data_notes(s: &Summary) -> String {
    let mut md = String::new();
    if !s.repairs.is_empty() {
        let _ = writeln!(md, "## Repairs made to the data ({})\n", s.repairs.len());
        for r in &s.repairs {
            let _ = writeln!(md, "- {r}");
        }
        md.push('\n');
    }
    if !s.warnings.is_empty() {
        md.push_str("## Warnings about the data\n\n");
        for w in &s.warnings {
            let _ = writeln!(md, "- {w}");
        }
        md.push('\n');
    }
    md
}

fn region_table(rows: &[RegionRow]) -> String {
    let mut md = String::from("| region | share | x before (mm) | x after (mm) | theta before (mrad) | theta after (mrad) |\n|---|---:|---:|---:|---:|---:|\n");
    for r in rows {
        if r.share == 0.0 {
            let _ = writeln!(md, "| {} | 0 % | - | - | - | - |", r.name);
            continue;
        }
        let _ = writeln!(
            md,
            "| {} | {:.0} % | {:.3} | {:.3} | {:.3} | {:.3} |",
            r.name,
            100.0 * r.share,
            1e3 * r.before[0],
            1e3 * r.after[0],
            1e3 * r.before[1],
            1e3 * r.after[1]
        );
    }
    md
}

fn tail(s: &Summary) -> String {
    let mut md = String::from("\n## Candidates, round by round\n\nEach missing effect fitted by its main parameter, and each effect already on refitted from its value (`refit from`); gain = held-out RMS reduction, BIC delta = held-out log-likelihood gain minus k ln n; `*` = significant; `bound` = the fitted value sits on its search range's end.\n");
    for (i, r) in s.rounds.iter().enumerate() {
        let _ = writeln!(md, "\nRound {} -> {}\n\n| effect | parameter | value | refit from | gain | BIC delta | | bound |\n|---|---|---:|---:|---:|---:|---|---|", i + 1, r.chosen.as_deref().unwrap_or("none significant: stop"));
        for c in &r.candidates {
            let from = c.refit_from.map_or(String::new(), |f| format!("{f:.6}"));
            let _ = writeln!(md, "| {} | {} | {:.6} | {from} | {:.1} % | {:.1} | {} | {} |", c.name, c.param, c.value, 100.0 * c.gain, c.bic_delta, if c.significant { "*" } else { "" }, c.at_bound.as_deref().unwrap_or(""));
        }
        for why in r.look_alikes.iter().chain(&r.contest) {
            let _ = writeln!(md, "\n{why}.");
        }
        for (name, why) in &r.rejected {
            let _ = writeln!(md, "\nNot named: `{name}` was significant on held-out data but {why} once added.");
        }
    }
    md.push_str("\n## Not tried\n\n");
    if s.skipped.is_empty() {
        md.push_str("(none)\n");
    }
    for k in &s.skipped {
        let _ = writeln!(md, "- `{}`: {}", k.name, k.reason);
    }
    md.push_str("\nEffects already on in the model are refitted, not added: viscous, coulomb (with its breakaway in proportion), stiction, dead_zone, delay, amp_lag, pivot_damping, angle_offset, back_emf.\n");
    md
}
