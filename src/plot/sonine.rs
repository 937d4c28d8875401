//! Sonine coefficients against tau (study fig. 4) and against e, and T_ss against e.

use anyhow::Result;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::Backend;
use super::data::{RunData, RunSummary, Summary};
use super::style::{self, A_COLORS, Bounds, FONT, HCS, Key, SIM, WHITE_NOISE};
use crate::noise::NoiseLaw;
use crate::theory::{
    a2_white_noise_first_sonine, hcs_brilliantov_poschel, hcs_sonine, heating_rate,
    steady_temperature, white_noise_sonine,
};

/// The e range the a_k(e) figure spans at least (physics.md's reference values).
const E_SPAN: [f64; 2] = [0.80, 0.95];
/// Lighter shades of the white-noise and HCS colours for the low-order closures (first Sonine,
/// Brilliantov-Poschel) beside the converged hierarchy.
const WHITE_NOISE_FIRST: RGBColor = RGBColor(240, 140, 140);
const HCS_BP: RGBColor = RGBColor(130, 180, 225);
/// The legend's shade of the lines of a run drawn beside (`granular plot --beside`).
const BESIDE_GREY: RGBColor = RGBColor(140, 140, 140);

/// The legend's name of a run drawn beside: its method, from its summary.
fn beside_label(other: &RunData) -> String {
    let dsmc = other.summary.as_ref().is_some_and(|s| {
        s.runs
            .iter()
            .any(|r| r.method == crate::scene::Method::Dsmc)
    });
    let method = if dsmc { "DSMC" } else { "MD" };
    format!("{method} (the run beside, thin)")
}

/// The legend's shade of the Brilliantov-Poschel lines (drawn in each a_k's colour, lighter).
const BP_GREY: RGBColor = RGBColor(175, 175, 175);
/// Height of the legend strip above multi-panel figures.
const LEGEND_STRIP: u32 = 50;

/// Indices of the series of `timeseries.csv` that have some finite a_k.
pub fn tau_panels(run: &RunData) -> Vec<usize> {
    (0..run.series.len())
        .filter(|&i| {
            run.series[i]
                .rows
                .iter()
                .any(|r| r.a.iter().any(|a| a.is_finite()))
        })
        .collect()
}

/// (rows, columns) of a grid of `n` panels: two columns from two panels on.
pub fn grid(n: usize) -> (usize, usize) {
    let cols = if n <= 1 { 1 } else { 2 };
    (n.div_ceil(cols).max(1), cols)
}

fn zero_line<DB: Backend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    x: &std::ops::Range<f64>,
) -> Result<()> {
    chart.draw_series(LineSeries::new(
        [(x.start, 0.0), (x.end, 0.0)],
        BLACK.mix(0.6).stroke_width(1),
    ))?;
    Ok(())
}

/// a2..a5 against tau, one panel per e, with the converged hierarchy's values as dashed lines:
/// of white noise for a heated run; for free cooling of the homogeneous cooling state, with
/// Brilliantov and Poschel's a2, a3 (the study's formula) as short dashes beside them.
///
/// `beside`: another run (the same scene under the other method, say), whose a_k(tau) at the
/// same e are drawn as thin lines in the same colours, labelled with its method.
pub fn vs_tau<DB: Backend>(
    root: &DrawingArea<DB, Shift>,
    run: &RunData,
    beside: Option<&RunData>,
) -> Result<()> {
    let root = root.titled("Sonine coefficients against τ", (FONT, style::CAPTION))?;
    let (legend, body) = root.split_vertically(LEGEND_STRIP);
    let panels = tau_panels(run);
    let cooling = run.summary.as_ref().is_some_and(|s| s.free_cooling());
    let mut keys: Vec<(Key, String)> = (0..4)
        .map(|k| {
            (
                Key::Line(A_COLORS[k], false),
                style::a_name(k + 2).to_string(),
            )
        })
        .collect();
    if !panels.is_empty() {
        let state = if cooling { "HCS" } else { "white-noise" };
        keys.push((
            Key::Line(style::GREY, true),
            format!("{state} theory (converged Sonine hierarchy)"),
        ));
        if cooling {
            keys.push((
                Key::Line(BP_GREY, true),
                "HCS, Brilliantov-Pöschel (a₂, a₃)".into(),
            ));
        }
        if let Some(other) = beside {
            keys.push((Key::Line(BESIDE_GREY, false), beside_label(other)));
        }
    }
    style::legend_strip(&legend, &keys)?;
    for (area, &i) in body.split_evenly(grid(panels.len())).iter().zip(&panels) {
        let s = &run.series[i];
        let (theory, bp) = if cooling {
            let (a2, a3) = hcs_brilliantov_poschel(s.e);
            (hcs_sonine(s.e), Some([a2, a3]))
        } else {
            (white_noise_sonine(s.e), None)
        };
        let mut y = Bounds::default();
        let mut tau = Bounds::default();
        y.add(0.0);
        for r in &s.rows {
            tau.add(r.tau);
            for k in 0..4 {
                y.add_err(r.a[k], r.a_err[k]);
            }
        }
        theory
            .iter()
            .chain(bp.iter().flatten())
            .for_each(|&v| y.add(v));
        let r = tau.linear(0.0);
        let x = r.start.min(0.0)..if r.end > 0.0 { r.end * 1.02 } else { 1.0 };
        let mut chart = ChartBuilder::on(area)
            .caption(format!("e = {}", style::fmt_e(s.e)), (FONT, style::DESC))
            .margin(14)
            .x_label_area_size(52)
            .y_label_area_size(96)
            .build_cartesian_2d(x.clone(), y.linear(0.08))?;
        style::mesh(&mut chart, "τ (collisions per particle)", "a₂, a₃, a₄, a₅")?;
        zero_line(&mut chart, &x)?;
        let other = beside.and_then(|b| b.series.iter().find(|o| (o.e - s.e).abs() < 1e-9));
        for k in 0..4 {
            let c = A_COLORS[k];
            if let Some(o) = other {
                let line = o.rows.iter().filter(|r| r.a[k].is_finite());
                chart.draw_series(LineSeries::new(
                    line.map(|r| (r.tau, r.a[k])),
                    c.mix(0.55).stroke_width(1),
                ))?;
            }
            let pts: Vec<(f64, f64, f64)> = s
                .rows
                .iter()
                .filter(|r| r.a[k].is_finite())
                .map(|r| {
                    let err = if r.a_err[k].is_finite() {
                        r.a_err[k]
                    } else {
                        0.0
                    };
                    (r.tau, r.a[k] - err, r.a[k] + err)
                })
                .collect();
            if pts.iter().any(|p| p.2 > p.1) {
                chart.draw_series(std::iter::once(Polygon::new(
                    style::band(&pts, f64::NEG_INFINITY),
                    c.mix(0.2).filled(),
                )))?;
            }
            let line = pts.iter().map(|p| (p.0, (p.1 + p.2) / 2.0));
            chart.draw_series(LineSeries::new(line, c.stroke_width(2)))?;
            chart.draw_series(DashedLineSeries::new(
                [(x.start, theory[k]), (x.end, theory[k])],
                10,
                6,
                c.stroke_width(2),
            ))?;
            if let Some(v) = bp.and_then(|bp| bp.get(k).copied()) {
                chart.draw_series(DashedLineSeries::new(
                    [(x.start, v), (x.end, v)],
                    3,
                    5,
                    c.mix(0.6).stroke_width(2),
                ))?;
            }
        }
    }
    Ok(())
}

/// The runs of `summary.json` sorted by e.
fn sorted_runs(summary: &Summary) -> Vec<&RunSummary> {
    let mut runs: Vec<&RunSummary> = summary.runs.iter().filter(|r| r.e.is_finite()).collect();
    runs.sort_by(|a, b| a.e.total_cmp(&b.e));
    runs
}

/// Steady-state a2..a5 against e: simulation against white-noise and HCS theory.
pub fn vs_e<DB: Backend>(root: &DrawingArea<DB, Shift>, summary: &Summary) -> Result<()> {
    let runs = sorted_runs(summary);
    let e_lo = runs.iter().map(|r| r.e).fold(E_SPAN[0], f64::min) - 0.03;
    let e_hi = (runs.iter().map(|r| r.e).fold(E_SPAN[1], f64::max) + 0.03).min(1.0);
    let x = e_lo..e_hi;
    let grid = style::linspace(e_lo, e_hi, 200);
    // The converged (K = 8) hierarchy of both states over the grid, solved once per e.
    let hierarchy: Vec<(f64, [f64; 4], [f64; 4])> = grid
        .iter()
        .map(|&e| (e, white_noise_sonine(e), hcs_sonine(e)))
        .collect();
    let curve = |k: usize, hcs: bool| -> Vec<(f64, f64)> {
        hierarchy
            .iter()
            .map(|(e, wn, h)| (*e, if hcs { h[k - 2] } else { wn[k - 2] }))
            .collect()
    };
    let root = root.titled(
        "Steady-state Sonine coefficients against e",
        (FONT, style::CAPTION),
    )?;
    let (legend, body) = root.split_vertically(LEGEND_STRIP);
    style::legend_strip(
        &legend,
        &[
            (Key::ErrorMarker(SIM), "simulation".into()),
            (
                Key::Line(WHITE_NOISE, false),
                "white noise, Sonine hierarchy (K = 8)".into(),
            ),
            (
                Key::Line(WHITE_NOISE_FIRST, true),
                "white noise, first Sonine (van Noije–Ernst)".into(),
            ),
            (
                Key::Line(HCS, false),
                "HCS, Sonine hierarchy (K = 8)".into(),
            ),
            (Key::Line(HCS_BP, true), "HCS, Brilliantov–Pöschel".into()),
        ],
    )?;
    for (area, k) in body.split_evenly((2, 2)).iter().zip(2..=5) {
        let sim: Vec<(f64, f64, f64)> = runs
            .iter()
            .filter_map(|r| r.a_k(k).map(|(v, err)| (r.e, v, err)))
            .collect();
        let wn = curve(k, false);
        let hcs = curve(k, true);
        let first_sonine: Vec<(f64, f64)> = match k {
            2 => grid
                .iter()
                .map(|&e| (e, a2_white_noise_first_sonine(e)))
                .collect(),
            _ => Vec::new(),
        };
        let bp: Vec<(f64, f64)> = match k {
            2 => grid
                .iter()
                .map(|&e| (e, hcs_brilliantov_poschel(e).0))
                .collect(),
            3 => grid
                .iter()
                .map(|&e| (e, hcs_brilliantov_poschel(e).1))
                .collect(),
            _ => Vec::new(),
        };
        let mut y = Bounds::default();
        y.add(0.0);
        sim.iter().for_each(|p| y.add_err(p.1, p.2));
        for p in wn.iter().chain(&hcs).chain(&first_sonine).chain(&bp) {
            y.add(p.1);
        }
        let mut chart = ChartBuilder::on(area)
            .caption(style::a_name(k), (FONT, style::DESC))
            .margin(14)
            .x_label_area_size(52)
            .y_label_area_size(96)
            .build_cartesian_2d(x.clone(), y.linear(0.08))?;
        style::mesh(
            &mut chart,
            "e (coefficient of restitution)",
            style::a_name(k),
        )?;
        zero_line(&mut chart, &x)?;
        chart.draw_series(DashedLineSeries::new(
            first_sonine,
            10,
            6,
            WHITE_NOISE_FIRST.stroke_width(2),
        ))?;
        chart.draw_series(DashedLineSeries::new(bp, 10, 6, HCS_BP.stroke_width(2)))?;
        chart.draw_series(LineSeries::new(wn, WHITE_NOISE.stroke_width(3)))?;
        chart.draw_series(LineSeries::new(hcs, HCS.stroke_width(3)))?;
        chart.draw_series(sim.iter().map(|&(e, v, err)| {
            ErrorBar::new_vertical(e, v - err, v, v + err, SIM.stroke_width(2), 10)
        }))?;
        chart.draw_series(
            sim.iter()
                .map(|&(e, v, _)| Circle::new((e, v), 5, SIM.filled())),
        )?;
    }
    Ok(())
}

/// The thermostat of the runs: (r, density, N, noise law), from the first run (None without
/// runs).
fn thermostat(runs: &[&RunSummary]) -> Option<(f64, f64, usize, NoiseLaw)> {
    runs.first().map(|r| (r.r, r.density, r.n, r.noise))
}

/// Measured T_ss against e with the energy balance (first-Sonine a2, a3 = 0; and the Sonine
/// hierarchy's a2, a3, dashed), and the relative deviation from the first-Sonine balance.
pub fn tss_vs_e<DB: Backend>(root: &DrawingArea<DB, Shift>, summary: &Summary) -> Result<()> {
    let runs: Vec<&RunSummary> = sorted_runs(summary)
        .into_iter()
        .filter(|r| r.t_ss.is_some_and(|t| t > 0.0 && t.is_finite()))
        .collect();
    let sim: Vec<(f64, f64, f64)> = runs
        .iter()
        .map(|r| {
            let err = r.t_ss_err.filter(|v| v.is_finite()).unwrap_or(0.0);
            (r.e, r.t_ss.unwrap_or(f64::NAN), err)
        })
        .collect();
    let e_min = sim.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let e_max = sim.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
    let x = e_min - 0.05..(e_max + 0.01).clamp(0.99, 1.0);
    let params = thermostat(&runs);
    let balance = |e: f64, a2: f64, a3: f64| {
        params.map(|(r, density, n, noise)| {
            steady_temperature(density, e, heating_rate(r, n, noise), a2, a3)
        })
    };
    let first = |e: f64| balance(e, a2_white_noise_first_sonine(e), 0.0);
    let e_grid = style::linspace(x.start, x.end.min(0.99), 200);
    let curve: Vec<(f64, f64)> = e_grid
        .iter()
        .filter_map(|&e| first(e).map(|t| (e, t)))
        .collect();
    let converged: Vec<(f64, f64)> = e_grid
        .iter()
        .filter_map(|&e| {
            let a = white_noise_sonine(e);
            balance(e, a[0], a[1]).map(|t| (e, t))
        })
        .collect();
    let root = root.titled("Steady-state temperature against e", (FONT, style::CAPTION))?;
    let (left, right) = root.split_horizontally(root.dim_in_pixel().0 / 2);

    let mut y = Bounds::default();
    sim.iter().for_each(|p| y.add_err(p.1, p.2));
    curve.iter().chain(&converged).for_each(|p| y.add(p.1));
    y.add(0.0);
    let y_range = 0.0..y.linear(0.06).end;
    let mut chart = ChartBuilder::on(&left)
        .caption("measured and theory", (FONT, style::DESC))
        .margin(16)
        .x_label_area_size(56)
        .y_label_area_size(90)
        .build_cartesian_2d(x.clone(), y_range.clone())?;
    style::mesh(&mut chart, "e (coefficient of restitution)", "T_ss")?;
    if !curve.is_empty() {
        chart
            .draw_series(LineSeries::new(curve, WHITE_NOISE.stroke_width(2)))?
            .label("energy balance, first-Sonine a₂")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], WHITE_NOISE.stroke_width(2))
            });
    }
    if !converged.is_empty() {
        chart
            .draw_series(DashedLineSeries::new(
                converged.iter().copied(),
                10,
                6,
                WHITE_NOISE.stroke_width(2),
            ))?
            .label("energy balance, Sonine hierarchy a₂, a₃ (K = 8)")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], WHITE_NOISE.stroke_width(2))
            });
    }
    chart.draw_series(sim.iter().map(|&(e, t, err)| {
        let lo = (t - err).max(y_range.start);
        ErrorBar::new_vertical(e, lo, t, t + err, SIM.stroke_width(2), 10)
    }))?;
    chart
        .draw_series(
            sim.iter()
                .map(|&(e, t, _)| Circle::new((e, t), 5, SIM.filled())),
        )?
        .label("simulation")
        .legend(|(x, y)| Circle::new((x + 12, y), 5, SIM.filled()));
    style::legend(&mut chart, SeriesLabelPosition::UpperLeft)?;

    if params.is_none() {
        right.draw(&Text::new(
            "no run with a steady temperature: no theory to compare with",
            (
                right.dim_in_pixel().0 as i32 / 2,
                right.dim_in_pixel().1 as i32 / 2,
            ),
            (FONT, style::DESC)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Center)),
        ))?;
        return Ok(());
    }
    let rel = |e: f64, v: f64| first(e).map_or(f64::NAN, |t| 100.0 * (v / t - 1.0));
    let dev: Vec<(f64, f64, f64)> = sim
        .iter()
        .map(|&(e, t, err)| (e, rel(e, t), rel(e, t + err) - rel(e, t)))
        .collect();
    let conv_dev: Vec<(f64, f64)> = converged.iter().map(|&(e, t)| (e, rel(e, t))).collect();
    let mut y = Bounds::default();
    y.add(0.0);
    dev.iter().for_each(|p| y.add_err(p.1, p.2));
    conv_dev.iter().for_each(|p| y.add(p.1));
    let mut chart = ChartBuilder::on(&right)
        .caption(
            "relative to the energy balance with first-Sonine a₂",
            (FONT, style::DESC),
        )
        .margin(16)
        .x_label_area_size(56)
        .y_label_area_size(90)
        .build_cartesian_2d(x.clone(), y.linear(0.1))?;
    style::mesh(
        &mut chart,
        "e (coefficient of restitution)",
        "T_ss / theory - 1 (%)",
    )?;
    zero_line(&mut chart, &x)?;
    chart.draw_series(DashedLineSeries::new(
        conv_dev,
        10,
        6,
        WHITE_NOISE.stroke_width(2),
    ))?;
    chart.draw_series(dev.iter().map(|&(e, v, err)| {
        ErrorBar::new_vertical(e, v - err, v, v + err, SIM.stroke_width(2), 10)
    }))?;
    chart.draw_series(
        dev.iter()
            .map(|&(e, v, _)| Circle::new((e, v), 5, SIM.filled())),
    )?;
    Ok(())
}
