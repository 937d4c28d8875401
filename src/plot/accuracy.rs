//! The accuracy-against-cost figure of `granular bench accuracy`: the bias of T_ss and of a2
//! against the finest kick interval, as a function of wall time, one line per e, with the
//! statistical error of each difference as a bar. Points are labelled by K, the kicks per mean
//! free time.

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::Backend;
use super::style::{self, FONT, LEGEND};
use crate::accuracy::AccuracyRow;

/// |bias| and its error for one row: (T in percent, a2 absolute).
fn biases(r: &AccuracyRow, fine: &AccuracyRow) -> [(f64, f64); 2] {
    let t_err =
        100.0 * ((r.t_ss_err / r.t_ss).powi(2) + (fine.t_ss_err / fine.t_ss).powi(2)).sqrt();
    let a_err = (r.a2_err.powi(2) + fine.a2_err.powi(2)).sqrt();
    [
        (100.0 * r.t_bias_vs_fine.abs(), t_err),
        (r.a2_bias_vs_fine.abs(), a_err),
    ]
}

/// Two panels: |T_ss / T_ss(finest) - 1| and |a2 - a2(finest)| against wall seconds, log-log.
pub fn draw<DB: Backend>(root: &DrawingArea<DB, Shift>, rows: &[AccuracyRow]) -> Result<()> {
    // One series per (backend, N, e), labelled by what varies.
    let key = |r: &AccuracyRow| (r.backend.clone(), r.n, r.e);
    let mut es: Vec<(String, usize, f64)> = Vec::new();
    for r in rows {
        if !es.contains(&key(r)) {
            es.push(key(r));
        }
    }
    let many_backends = es.iter().any(|k| k.0 != es[0].0);
    let many_ns = es.iter().any(|k| k.1 != es[0].1);
    let label = |k: &(String, usize, f64)| {
        let mut s = format!("e = {}", style::fmt_e(k.2));
        if many_ns {
            s += &format!(", N = {}", k.1);
        }
        if many_backends {
            s += &format!(", {}", k.0);
        }
        s
    };
    let panels = root.split_evenly((1, 2));
    let titles = ["|T_ss / T_ss(finest dt) - 1|  (%)", "|a₂ - a₂(finest dt)|"];
    for (p, (area, title)) in panels.iter().zip(titles).enumerate() {
        let mut points = Vec::new();
        for (i, k) in es.iter().enumerate() {
            let group: Vec<&AccuracyRow> = rows.iter().filter(|r| key(r) == *k).collect();
            let Some(fine) = group
                .iter()
                .max_by(|a, b| a.kicks_per_free_time.total_cmp(&b.kicks_per_free_time))
            else {
                continue;
            };
            for r in &group {
                if r.kicks_per_free_time == fine.kicks_per_free_time {
                    continue;
                }
                let (b, err) = biases(r, fine)[p];
                points.push((i, r.kicks_per_free_time, r.wall_s, b, err));
            }
        }
        let floor = |x: f64| x.max(1e-6);
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for &(_, _, _, b, err) in &points {
            lo = lo.min(floor(b)).min(floor(err));
            hi = hi.max(b + err);
        }
        let (wlo, whi) = points.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
            (a.min(p.2), b.max(p.2))
        });
        if points.is_empty() || hi.is_nan() || hi <= 0.0 {
            continue;
        }
        let mut chart = ChartBuilder::on(area)
            .caption(title, (FONT, style::CAPTION))
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(90)
            .build_cartesian_2d(
                style::log_axis(wlo * 0.8..whi * 1.25),
                style::log_axis(lo * 0.5..hi * 2.0),
            )?;
        style::mesh(
            &mut chart,
            "wall time per point (s)",
            if p == 0 {
                "bias of T_ss (%)"
            } else {
                "bias of a₂"
            },
        )?;
        for (i, k) in es.iter().enumerate() {
            let color = style::e_color(i);
            // Joined in order of K, the knob, not of the (noisy) wall time.
            let mut mine: Vec<_> = points.iter().filter(|q| q.0 == i).collect();
            mine.sort_by(|a, b| a.1.total_cmp(&b.1));
            let line: Vec<(f64, f64)> = mine.iter().map(|q| (q.2, floor(q.3))).collect();
            chart
                .draw_series(LineSeries::new(line, color.stroke_width(2)))?
                .label(label(k))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
                });
            for q in points.iter().filter(|q| q.0 == i) {
                let (x, y) = (q.2, floor(q.3));
                chart.draw_series(std::iter::once(Circle::new((x, y), 5, color.filled())))?;
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(x, floor(q.3 - q.4).max(lo * 0.5)), (x, q.3 + q.4)],
                    color.stroke_width(1),
                )))?;
                chart.draw_series(std::iter::once(Text::new(
                    format!("K={}", q.1),
                    (x, y),
                    (FONT, LEGEND - 4),
                )))?;
            }
        }
        style::legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    Ok(())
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
