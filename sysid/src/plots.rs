//! SVG plots: measured vs simulated before and after, the residual by
//! region, and static fits. plotters' SVG backend writes text as SVG
//! elements, so no system font library is needed.

use std::path::Path;

use env_core::sensors::wrap_angle;
use plotters::prelude::*;

use crate::data::Log;
use crate::error::Error;
use crate::regions::RegionRow;
use crate::segment::Prediction;

/// plotters' errors are generic over the backend: the drawing code keeps
/// them boxed, and each public function turns them into [`crate::Error`].
type PlotResult = Result<(), Box<dyn std::error::Error>>;

/// Most points drawn per series: a 60 s log at 200 Hz is decimated 4x.
const MAX_POINTS: usize = 3000;

fn decimate(t: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let step = (t.len() / MAX_POINTS).max(1);
    t.iter().zip(y).step_by(step).map(|(a, b)| (*a, *b)).collect()
}

fn bounds(series: &[&[f64]]) -> (f64, f64) {
    let (lo, hi) = series
        .iter()
        .flat_map(|s| s.iter())
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (lo - pad, hi + pad)
}

/// Measured vs simulated x and theta (theta as the deviation from the
/// log's rest angle, 0 upright or pi hanging, so the potentiometer seam does not show).
pub fn replay(path: &Path, log: &Log, before: &Prediction, after: &Prediction) -> crate::error::Result<()> {
    draw_replay(path, log, before, after).map_err(Error::output(format!("plot {}", path.display())))
}

fn draw_replay(path: &Path, log: &Log, before: &Prediction, after: &Prediction) -> PlotResult {
    let root = SVGBackend::new(path, (1100, 750)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((2, 1));
    let mut med: Vec<f64> = log.theta_rad.iter().map(|t| wrap_angle(*t).abs()).collect();
    med.sort_by(|a, b| a.total_cmp(b));
    let eq = if med[med.len() / 2] > std::f64::consts::FRAC_PI_2 { std::f64::consts::PI } else { 0.0 };
    let dev = |v: &[f64]| -> Vec<f64> { v.iter().map(|t| wrap_angle(t - eq)).collect() };
    let channels: [(&str, Vec<f64>, Vec<f64>, Vec<f64>); 2] = [
        ("cart position x (m)", log.x_m.clone(), before.x_m.clone(), after.x_m.clone()),
        (if eq == 0.0 { "angle theta from upright (rad)" } else { "angle theta - pi, hanging (rad)" }, dev(&log.theta_rad), dev(&before.theta_rad), dev(&after.theta_rad)),
    ];
    let (t0, t1) = (log.t_s[0], *log.t_s.last().unwrap());
    for (area, (label, m, b, a)) in panels.iter().zip(channels.iter()) {
        let (y0, y1) = bounds(&[m, b, a]);
        let mut chart = ChartBuilder::on(area)
            .caption(*label, ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(t0..t1, y0..y1)?;
        chart.configure_mesh().x_desc("t (s)").draw()?;
        let lines = [("measured", m, BLACK), ("model before", b, RED), ("model after", a, BLUE)];
        for (name, y, color) in lines {
            chart
                .draw_series(LineSeries::new(decimate(&log.t_s, y), color.stroke_width(1)))?
                .label(name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        }
        chart.configure_series_labels().background_style(WHITE.mix(0.85)).border_style(BLACK).draw()?;
    }
    root.present()?;
    Ok(())
}

/// RMS residual per region and channel, before (red) and after (blue).
pub fn regions(path: &Path, rows: &[RegionRow], channels: &[&str]) -> crate::error::Result<()> {
    draw_regions(path, rows, channels).map_err(Error::output(format!("plot {}", path.display())))
}

fn draw_regions(path: &Path, rows: &[RegionRow], channels: &[&str]) -> PlotResult {
    let root = SVGBackend::new(path, (1100, 380 * channels.len() as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((channels.len(), 1));
    for (c, (area, name)) in panels.iter().zip(channels).enumerate() {
        let top = rows.iter().flat_map(|r| [r.before[c], r.after[c]]).filter(|v| v.is_finite()).fold(0.0f64, f64::max).max(1e-12) * 1.1;
        let mut chart = ChartBuilder::on(area)
            .caption(format!("RMS residual of {name} by region (red: before, blue: after)"), ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..rows.len() as f64, 0.0..top)?;
        let labels: Vec<String> = rows.iter().map(|r| r.name.split(" (").next().unwrap_or(&r.name).to_string()).collect();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(rows.len() * 2 + 1)
            .x_label_formatter(&|x| {
                let i = x.floor() as usize;
                if (x - i as f64 - 0.5).abs() < 0.26 && i < labels.len() {
                    labels[i].clone()
                } else {
                    String::new()
                }
            })
            .draw()?;
        for (i, r) in rows.iter().enumerate() {
            let x = i as f64;
            let b = if r.before[c].is_finite() { r.before[c] } else { 0.0 };
            let a = if r.after[c].is_finite() { r.after[c] } else { 0.0 };
            chart.draw_series([Rectangle::new([(x + 0.1, 0.0), (x + 0.48, b)], RED.filled())])?;
            chart.draw_series([Rectangle::new([(x + 0.52, 0.0), (x + 0.9, a)], BLUE.filled())])?;
        }
    }
    root.present()?;
    Ok(())
}

/// A static table: measured and predicted output against the input.
pub fn static_fit(path: &Path, title: &str, input: &[f64], measured: &[f64], before: &[f64], after: &[f64]) -> crate::error::Result<()> {
    draw_static_fit(path, title, input, measured, before, after).map_err(Error::output(format!("plot {}", path.display())))
}

fn draw_static_fit(path: &Path, title: &str, input: &[f64], measured: &[f64], before: &[f64], after: &[f64]) -> PlotResult {
    let root = SVGBackend::new(path, (900, 550)).into_drawing_area();
    root.fill(&WHITE)?;
    let (x0, x1) = bounds(&[input]);
    let (y0, y1) = bounds(&[measured, before, after]);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart.configure_mesh().draw()?;
    let pts = |y: &[f64]| -> Vec<(f64, f64)> { input.iter().copied().zip(y.iter().copied()).collect() };
    chart
        .draw_series(pts(measured).into_iter().map(|p| Circle::new(p, 4, BLACK.filled())))?
        .label("measured")
        .legend(|(x, y)| Circle::new((x + 10, y), 4, BLACK.filled()));
    for (name, y, color) in [("model before", before, RED), ("model after", after, BLUE)] {
        chart
            .draw_series(LineSeries::new(pts(y), color.stroke_width(2)))?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.85)).border_style(BLACK).draw()?;
    root.present()?;
    Ok(())
}
