//! Runs the report's LQR cases from 0.2 rad (report eq. 49) on the shipped
//! profiles and prints the response figures.

use baselines::controllers::ReportCase;
use baselines::{metrics, rollout};
use env_core::{Profile, Scenario};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seconds = 30.0;
    println!("report's LQR from theta0 = 0.2 rad, {seconds} s, measured states, seed 0");
    println!(
        "{:<18} {:<24} {:>7} {:>9} {:>8} {:>9} {:>9} {:>9} {:>10}",
        "profile", "controller", "success", "upright_s", "settle_s", "rms_th", "peak_cmd", "max|x|", "max|x|>10s"
    );
    for name in env_core::profile::BUILTIN_PROFILES {
        for case in [ReportCase::CurrentDeadZone, ReportCase::VoltageFiltered] {
            let mut p = Profile::builtin(name)?;
            p.actuation = case.actuation();
            let mut c = case.controller();
            let tr = rollout::run(&p, &Scenario::default(), &mut c, seconds, 0)?;
            let f = metrics::figures(&tr, 0.5);
            println!(
                "{:<18} {:<24} {:>7} {:>9.2} {:>8.2} {:>9.4} {:>9.2} {:>9.3} {:>10.3}",
                name, case.name(), f.success, f.time_upright_s, f.settling_time_s, f.rms_theta_rad, f.peak_command,
                f.max_abs_x_m, f.max_abs_x_after_10s_m
            );
        }
    }
    Ok(())
}
