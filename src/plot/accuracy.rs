//! The figures of `granular bench accuracy`: the bias of T_ss and of a2 against the kick interval
//! dt, relative to the dt -> 0 extrapolation, with the study's statistical error and each
//! point's cost (`accuracy`), and the N sweep at fixed samples (`accuracy_n`); the Pareto figure
//! of error against cost is in [`super::pareto`].

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::Backend;
use super::style::{self, FONT, LEGEND};
use crate::formats::bench::AccuracyRow;
use crate::statistics::accuracy::{GroupFit, fit_groups};

/// Two panels, T_ss / T_ss(dt -> 0) - 1 (%) and a2 - a2(dt -> 0), against dt (log), one series
/// per (backend, N, e) with at least 3 values of K: the measured points with their standard
/// errors, the fitted bias (c1 dt or c2 dt^2, [`fit_groups`]), and the study's standard
/// error as a dashed band, so that the largest admissible dt is where the line leaves the band.
/// Each point is labelled with its cost in us per particle and collision.
pub fn draw<DB: Backend>(root: &DrawingArea<DB, Shift>, rows: &[AccuracyRow]) -> Result<()> {
    let (fits, label_of) = fitted_groups(rows);
    let titles = ["T_ss / T_ss(dt → 0) - 1  (%)", "a₂ - a₂(dt → 0)"];
    for (p, (area, title)) in root.split_evenly((1, 2)).iter().zip(titles).enumerate() {
        // (series, dt, bias, error, cost) and per series (c1, study error).
        let mut points = Vec::new();
        let mut lines = Vec::new();
        for (i, f) in fits.iter().enumerate() {
            let (model, band) = if p == 0 {
                (f.t_rel, 100.0 * f.study_t_rel_err)
            } else {
                (f.a2, f.study_a2_err)
            };
            let percent = if p == 0 { 100.0 } else { 1.0 };
            for r in rows.iter().filter(|r| in_group(r, f)) {
                let (v, err) = bias(r, f, p);
                points.push((i, r.dt, percent * v, percent * err, r.us_per_particle_tau));
            }
            lines.push((i, model, percent, band));
        }
        if points.is_empty() {
            continue;
        }
        let (dlo, dhi) = points.iter().fold((f64::INFINITY, 0.0f64), |(a, b), q| {
            (a.min(q.1), b.max(q.1))
        });
        let (lo, hi) = points.iter().fold((0.0f64, 0.0f64), |(a, b), q| {
            (a.min(q.2 - q.3), b.max(q.2 + q.3))
        });
        let pad = 0.1 * (hi - lo).max(1e-12);
        let (xlo, xhi) = (dlo * 0.5, dhi * 1.6);
        let mut chart = ChartBuilder::on(area)
            .caption(title, (FONT, style::CAPTION))
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(90)
            .build_cartesian_2d(style::log_axis(xlo..xhi), (lo - pad)..(hi + pad))?;
        style::mesh(&mut chart, "kick interval dt", title)?;
        for &(i, model, percent, band) in &lines {
            let f = &fits[i];
            let color = style::e_color(i);
            let label = label_of(f);
            let curve: Vec<(f64, f64)> = (0..=60)
                .map(|k| {
                    let x = xlo * (xhi / xlo).powf(k as f64 / 60.0);
                    (x, percent * model.bias(x))
                })
                .collect();
            chart
                .draw_series(LineSeries::new(curve, color.stroke_width(2)))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
                });
            for y in [band, -band] {
                chart.draw_series(DashedLineSeries::new(
                    vec![(xlo, y), (xhi, y)],
                    6,
                    4,
                    color.stroke_width(1),
                ))?;
            }
        }
        for &(i, x, v, err, cost) in &points {
            let color = style::e_color(i);
            chart.draw_series(std::iter::once(Circle::new((x, v), 5, color.filled())))?;
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(x, v - err), (x, v + err)],
                color.stroke_width(1),
            )))?;
            chart.draw_series(std::iter::once(Text::new(
                format!("{cost:.0} us"),
                (x, v),
                (FONT, LEGEND - 6),
            )))?;
        }
        style::legend(&mut chart, SeriesLabelPosition::LowerLeft)?;
    }
    Ok(())
}

/// The dt -> 0 fits of `rows` ([`fit_groups`]) and the legend label of each:
/// its e, and its N and backend where the fits differ in them.
pub fn fitted_groups(rows: &[AccuracyRow]) -> (Vec<GroupFit>, impl Fn(&GroupFit) -> String) {
    let fits = fit_groups(rows);
    let many_ns = fits.iter().any(|f| f.n != fits[0].n);
    let many_backends = fits.iter().any(|f| f.backend != fits[0].backend);
    let many_laws = fits.iter().any(|f| f.noise != fits[0].noise);
    let label_of = move |f: &GroupFit| {
        let mut label = format!("e = {}", style::fmt_e(f.e));
        if many_ns {
            label += &format!(", N = {}", f.n);
        }
        if many_backends {
            label += &format!(", {}", f.backend);
        }
        if many_laws {
            label += &format!(", {} xi", f.noise);
        }
        label
    };
    (fits, label_of)
}

/// The bias of the point `r` against the dt -> 0 extrapolation of its group's fit `f`, with the
/// point's standard error: T_ss / T_ss(dt -> 0) - 1 (relative) for panel `p` = 0, a2 - a2(dt -> 0)
/// otherwise.
pub fn bias(r: &AccuracyRow, f: &GroupFit, p: usize) -> (f64, f64) {
    if p == 0 {
        let x0 = f.t_rel.x0[0];
        (r.t_ss / r.t_theory / x0 - 1.0, r.t_ss_err / r.t_theory / x0)
    } else {
        (r.a2 - f.a2.x0[0], r.a2_err)
    }
}

/// Whether the row `r` belongs to the group of the fit `f` (backend, N, e and law of xi).
pub fn in_group(r: &AccuracyRow, f: &GroupFit) -> bool {
    let law = if r.noise.is_empty() {
        "uniform"
    } else {
        &r.noise
    };
    r.backend == f.backend && r.n == f.n && r.e == f.e && law == f.noise
}

/// Whether `rows` hold an N sweep: some (backend, e, K) at more than one N.
pub fn has_n_sweep(rows: &[AccuracyRow]) -> bool {
    rows.iter().any(|a| {
        rows.iter().any(|b| {
            a.backend == b.backend
                && a.e == b.e
                && a.kicks_per_free_time == b.kicks_per_free_time
                && a.n != b.n
        })
    })
}

/// The N sweep: T_ss / T_theory - 1 (%) and a2 - a2(theory) with their standard errors against
/// N (log), one series per (backend, e, K); points labelled with the cost per particle and
/// collision (us).
pub fn draw_n<DB: Backend>(root: &DrawingArea<DB, Shift>, rows: &[AccuracyRow]) -> Result<()> {
    let key = |r: &AccuracyRow| (r.backend.clone(), r.e, r.kicks_per_free_time);
    let mut keys: Vec<(String, f64, f64)> = Vec::new();
    for r in rows {
        if !keys.contains(&key(r)) {
            keys.push(key(r));
        }
    }
    let value = |r: &AccuracyRow, p: usize| {
        if p == 0 {
            (
                100.0 * (r.t_ss / r.t_theory - 1.0),
                100.0 * r.t_ss_err / r.t_theory,
            )
        } else {
            (r.a2 - r.a2_theory, r.a2_err)
        }
    };
    let (nlo, nhi) = rows.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| {
        (a.min(r.n as f64), b.max(r.n as f64))
    });
    let titles = ["T_ss / T_theory - 1  (%)", "a₂ - a₂(theory)"];
    for (p, (area, title)) in root.split_evenly((1, 2)).iter().zip(titles).enumerate() {
        let (lo, hi) = rows.iter().fold((0.0f64, 0.0f64), |(a, b), r| {
            let (v, e) = value(r, p);
            (a.min(v - e), b.max(v + e))
        });
        let pad = 0.1 * (hi - lo).max(1e-12);
        let mut chart = ChartBuilder::on(area)
            .caption(title, (FONT, style::CAPTION))
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(90)
            .build_cartesian_2d(
                style::log_axis(nlo * 0.7..nhi * 1.4),
                (lo - pad)..(hi + pad),
            )?;
        style::mesh(&mut chart, "N (fixed N × window × seeds)", title)?;
        chart.draw_series(LineSeries::new(
            vec![(nlo * 0.7, 0.0), (nhi * 1.4, 0.0)],
            BLACK.stroke_width(1),
        ))?;
        for (i, k) in keys.iter().enumerate() {
            let color = style::e_color(i);
            let mut mine: Vec<&AccuracyRow> = rows.iter().filter(|r| key(r) == *k).collect();
            mine.sort_by_key(|r| r.n);
            let pts: Vec<(f64, f64)> = mine.iter().map(|r| (r.n as f64, value(r, p).0)).collect();
            chart
                .draw_series(LineSeries::new(pts, color.stroke_width(2)))?
                .label(format!("e = {}, K = {}, {}", style::fmt_e(k.1), k.2, k.0))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
                });
            for r in mine {
                let (x, (v, e)) = (r.n as f64, value(r, p));
                chart.draw_series(std::iter::once(Circle::new((x, v), 5, color.filled())))?;
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(x, v - e), (x, v + e)],
                    color.stroke_width(1),
                )))?;
                chart.draw_series(std::iter::once(Text::new(
                    format!("{:.1} us", r.us_per_particle_tau),
                    (x, v),
                    (FONT, LEGEND - 4),
                )))?;
            }
        }
        style::legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    Ok(())
}
