//! The temperature figures (study figs. 1 and 2) and the velocity distributions (fig. 3).

use std::f64::consts::PI;

use anyhow::Result;
use plotters::coord::Shift;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::Backend;
use super::data::RunData;
use super::style::{self, Bounds, FONT};
use crate::theory::{haff_rate_per_collision, white_noise_sonine};

/// Whether some sample has tau > 0 (needed for the log-log figure).
pub fn has_positive_tau(run: &RunData) -> bool {
    run.series
        .iter()
        .any(|s| s.rows.iter().any(|r| r.tau > 0.0))
}

/// T(tau)/T(0) per e with its error band and Haff's law; with `log_tau` also log x and the
/// steady-state T_ss/T(0) of `summary.json` as dashed lines.
pub fn temperature<DB: Backend>(
    root: &DrawingArea<DB, Shift>,
    run: &RunData,
    log_tau: bool,
) -> Result<()> {
    let mut y = Bounds::default();
    let mut tau = Bounds::default();
    for s in &run.series {
        for r in s.rows.iter().filter(|r| !log_tau || r.tau > 0.0) {
            tau.add(r.tau);
            y.add_err(r.t / s.t0, r.t_err / s.t0);
        }
        if log_tau && let Some(t_ss) = steady_t(run, s.e) {
            y.add(t_ss / s.t0);
        }
    }
    let y_range = y.log(1.25);
    let seeds = run.series.iter().filter_map(|s| s.seeds).max();
    let mut caption = if log_tau {
        "Granular temperature, log-log".to_string()
    } else {
        "Granular temperature, semilog".to_string()
    };
    if let Some(seeds) = seeds {
        let plural = if seeds == 1 { "" } else { "s" };
        caption += &format!(" (mean of {seeds} seed{plural})");
    }
    if log_tau {
        let x = tau.log(1.0);
        let x = x.start..x.end * 1.1;
        temperature_chart(root, run, style::log_axis(x.clone()), x, y_range, caption)
    } else {
        let r = tau.linear(0.0);
        let end = if r.end > 0.0 { r.end * 1.02 } else { 1.0 };
        let x = r.start.min(0.0)..end;
        temperature_chart(root, run, x.clone(), x, y_range, caption)
    }
}

fn steady_t(run: &RunData, e: f64) -> Option<f64> {
    let t = run.summary.as_ref()?.run(e)?.t_ss?;
    (t > 0.0 && t.is_finite()).then_some(t)
}

fn temperature_chart<DB: Backend, X>(
    root: &DrawingArea<DB, Shift>,
    run: &RunData,
    x_spec: X,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    caption: String,
) -> Result<()>
where
    X: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
{
    let log_tau = x.start > 0.0;
    let mut chart = ChartBuilder::on(root)
        .caption(caption, (FONT, style::CAPTION))
        .margin(16)
        .x_label_area_size(56)
        .y_label_area_size(90)
        .build_cartesian_2d(x_spec, style::log_axis(y.clone()))?;
    style::mesh(&mut chart, "τ (collisions per particle)", "T(τ)/T(0)")?;
    for (i, s) in run.series.iter().enumerate() {
        let c = style::e_color(i);
        let pts: Vec<(f64, f64, f64)> = s
            .rows
            .iter()
            .filter(|r| !log_tau || r.tau > 0.0)
            .map(|r| {
                let (v, err) = (r.t / s.t0, r.t_err / s.t0);
                let err = if err.is_finite() { err } else { 0.0 };
                (r.tau, v, err)
            })
            .map(|(t, v, err)| (t, (v - err).max(y.start), (v + err).min(y.end)))
            .collect();
        if pts.iter().any(|p| p.2 > p.1) {
            chart.draw_series(std::iter::once(Polygon::new(
                style::band(&pts, y.start),
                c.mix(0.25).filled(),
            )))?;
        }
        let line: Vec<(f64, f64)> = s
            .rows
            .iter()
            .filter(|r| !log_tau || r.tau > 0.0)
            .map(|r| (r.tau, r.t / s.t0))
            .collect();
        chart
            .draw_series(LineSeries::new(line.clone(), c.stroke_width(2)))?
            .label(format!("e = {}", style::fmt_e(s.e)))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
        chart.draw_series(
            style::thin(&line, 40)
                .into_iter()
                .map(|p| Circle::new(p, 3, c.filled())),
        )?;
        // Haff's law, cut where it leaves the plot.
        let rate = haff_rate_per_collision(s.e, 0.0, 0.0);
        let end = if rate < 0.0 {
            (y.start.ln() / rate).min(x.end)
        } else {
            x.end
        };
        let start = x.start.max(0.0);
        if end > start {
            let taus = if log_tau {
                style::logspace(start, end, 200)
            } else {
                style::linspace(start, end, 200)
            };
            let haff = taus.into_iter().map(|t| (t, (rate * t).exp().min(y.end)));
            let dark = RGBColor(c.0 / 2, c.1 / 2, c.2 / 2);
            chart.draw_series(LineSeries::new(haff, dark.stroke_width(1)))?;
        }
        if log_tau && let Some(t_ss) = steady_t(run, s.e) {
            let level = t_ss / s.t0;
            chart.draw_series(DashedLineSeries::new(
                [(x.start, level), (x.end, level)],
                10,
                6,
                c.stroke_width(2),
            ))?;
        }
    }
    chart
        .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
        .label("Haff's law exp(-(1-e²)τ/3)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style::GREY.stroke_width(1)));
    if log_tau && run.series.iter().any(|s| steady_t(run, s.e).is_some()) {
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
            .label("steady state T_ss/T(0)")
            .legend(|(x, y)| {
                DashedPathElement::new(vec![(x, y), (x + 24, y)], 7, 4, style::GREY.stroke_width(2))
            });
    }
    style::legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    Ok(())
}

/// f(v_x) of the `index`-th e of `vdf.csv`: points with error bars against the Maxwellian and
/// the first-Sonine correction with the theory a2; linear y left, log y right.
pub fn vdf<DB: Backend>(root: &DrawingArea<DB, Shift>, run: &RunData, index: usize) -> Result<()> {
    let vdf = &run.vdf[index];
    let e = vdf.e;
    let color = run
        .series
        .iter()
        .position(|s| (s.e - e).abs() < 1e-9)
        .map_or(style::e_color(index), style::e_color);
    let mut title = format!(
        "Steady-state velocity distribution, e = {}",
        style::fmt_e(e)
    );
    if let Some((a2, err)) = run.summary.as_ref().and_then(|s| s.run(e)?.a_k(2)) {
        title += &format!("   (measured a₂ = {})", style::fmt_pm(a2, err));
    }
    let root = root.titled(&title, (FONT, style::CAPTION))?;
    let (a2, source) = (white_noise_sonine(e)[0], "converged");
    let panel = VdfPanel {
        color,
        points: vdf
            .rows
            .iter()
            .filter(|r| r.f.is_finite())
            .map(|r| (r.x, r.f, if r.f_err.is_finite() { r.f_err } else { 0.0 }))
            .collect(),
        a2,
        sonine_label: format!("first Sonine correction, a₂ = {a2:.5} ({source} theory)"),
    };
    let xmax = panel.points.iter().map(|p| p.0.abs()).fold(1.0, f64::max) * 1.05;
    let grid = style::linspace(-xmax, xmax, 400);
    let mut y = Bounds::default();
    for p in &panel.points {
        y.add_err(p.1, p.2);
    }
    for &x in &grid {
        y.add(maxwell(x));
        y.add(panel.sonine(x).max(0.0));
    }
    let (left, right) = root.split_horizontally(root.dim_in_pixel().0 / 2);
    let lin = 0.0..y.linear(0.0).end * 1.08;
    let chart = panel_chart(&left, "linear scale").build_cartesian_2d(-xmax..xmax, lin.clone())?;
    panel.draw(chart, &grid, lin, false)?;
    let log = y.log(1.5);
    let chart = panel_chart(&right, "log scale")
        .build_cartesian_2d(-xmax..xmax, style::log_axis(log.clone()))?;
    panel.draw(chart, &grid, log, true)
}

/// exp(-x^2/2) / sqrt(2 pi).
fn maxwell(x: f64) -> f64 {
    (-x * x / 2.0).exp() / (2.0 * PI).sqrt()
}

fn panel_chart<'a, 'b, DB: Backend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
) -> ChartBuilder<'a, 'b, DB> {
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(caption, (FONT, style::DESC))
        .margin(16)
        .x_label_area_size(56)
        .y_label_area_size(90);
    builder
}

/// What one panel of a velocity-distribution figure shows.
struct VdfPanel {
    color: RGBColor,
    /// (x, f, error of f).
    points: Vec<(f64, f64, f64)>,
    a2: f64,
    sonine_label: String,
}

impl VdfPanel {
    /// The Maxwellian with the first Sonine correction: the marginal of the three-dimensional
    /// a2 term keeps a2, f(x) = M(x) (1 + a2 (x^4 - 6 x^2 + 3) / 8).
    fn sonine(&self, x: f64) -> f64 {
        maxwell(x) * (1.0 + self.a2 * (x.powi(4) - 6.0 * x * x + 3.0) / 8.0)
    }

    fn draw<'a, DB: Backend + 'a, Y>(
        &self,
        mut chart: ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>,
        grid: &[f64],
        y: std::ops::Range<f64>,
        with_legend: bool,
    ) -> Result<()>
    where
        Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        style::mesh(&mut chart, "x = v_x / √T", "f(v_x)")?;
        let clamp = |v: f64| v.clamp(y.start, y.end);
        chart
            .draw_series(LineSeries::new(
                grid.iter().map(|&x| (x, clamp(maxwell(x)))),
                BLACK.stroke_width(2),
            ))?
            .label("Maxwellian exp(-x²/2)/√(2π)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], BLACK.stroke_width(2)));
        let curve: Vec<(f64, f64)> = grid
            .iter()
            .map(|&x| (x, self.sonine(x)))
            .filter(|p| y.contains(&p.1))
            .collect();
        chart
            .draw_series(DashedLineSeries::new(
                curve,
                9,
                5,
                style::GREY.stroke_width(2),
            ))?
            .label(self.sonine_label.clone())
            .legend(|(x, y)| {
                DashedPathElement::new(vec![(x, y), (x + 24, y)], 7, 4, style::GREY.stroke_width(2))
            });
        let shown = || self.points.iter().filter(|p| y.contains(&p.1));
        let c = self.color;
        chart.draw_series(shown().map(|&(x, f, err)| {
            ErrorBar::new_vertical(x, clamp(f - err), f, clamp(f + err), c.stroke_width(1), 6)
        }))?;
        chart
            .draw_series(shown().map(|&(x, f, _)| Circle::new((x, f), 4, c.filled())))?
            .label("simulation (mean ± s.e.)")
            .legend(move |(x, y)| Circle::new((x + 12, y), 4, c.filled()));
        if with_legend {
            style::legend(&mut chart, SeriesLabelPosition::LowerMiddle)?;
        }
        Ok(())
    }
}
