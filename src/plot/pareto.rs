//! The Pareto figure of `granular bench accuracy` (`accuracy_pareto`): the error of each point
//! against the dt -> 0 extrapolation, against its cost.

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::Backend;
use super::accuracy::{bias, fitted_groups, in_group};
use super::style::{self, FONT, LEGEND};
use crate::formats::bench::AccuracyRow;

/// Two panels, |T_ss / T_ss(dt → 0) - 1| and |a2 - a2(dt → 0)| (log), against the cost of a
/// sample, the engine-plus-stage microseconds per particle and collision of the CSV's
/// `us_per_particle_tau` (log): one series per (backend, N, e, law of xi) with a dt -> 0 fit
/// ([`crate::statistics::accuracy::fit_groups`]), joined in order of K by a thin line (one pixel: thicker
/// polylines get miter spikes where a noisy cost turns back), each point with its standard error
/// and labelled with K. The study's statistical error of each series is a dashed horizontal
/// line: points below it are as accurate as the study needs, and the cheapest of them is the
/// knee. Error bars that reach zero are clipped at the bottom of the axis.
pub fn draw<DB: Backend>(root: &DrawingArea<DB, Shift>, rows: &[AccuracyRow]) -> Result<()> {
    let (fits, label_of) = fitted_groups(rows);
    let titles = ["|T_ss / T_ss(dt → 0) - 1|", "|a₂ - a₂(dt → 0)|"];
    for (p, (area, title)) in root.split_evenly((1, 2)).iter().zip(titles).enumerate() {
        // Per series: (K, cost, |bias|, error) sorted by K, and the study's error.
        let mut series = Vec::new();
        for f in &fits {
            let mut pts: Vec<(f64, f64, f64, f64)> = rows
                .iter()
                .filter(|r| in_group(r, f) && r.us_per_particle_tau > 0.0)
                .map(|r| {
                    let (v, err) = bias(r, f, p);
                    (r.kicks_per_free_time, r.us_per_particle_tau, v.abs(), err)
                })
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let band = if p == 0 {
                f.study_t_rel_err
            } else {
                f.study_a2_err
            };
            series.push((f, pts, band));
        }
        let all = || series.iter().flat_map(|s| s.1.iter());
        if all().next().is_none() {
            continue;
        }
        let (clo, chi) = all().fold((f64::INFINITY, 0.0f64), |(a, b), q| {
            (a.min(q.1), b.max(q.1))
        });
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let ylo = series
            .iter()
            .flat_map(|s| s.1.iter().map(|q| q.2).chain([s.2]))
            .filter(|&v| positive(v))
            .fold(f64::INFINITY, f64::min);
        let yhi = all()
            .map(|q| q.2 + q.3)
            .chain(series.iter().map(|s| s.2))
            .filter(|&v| positive(v))
            .fold(0.0, f64::max);
        let (ylo, yhi) = if positive(ylo) && yhi > ylo {
            (ylo / 3.0, yhi * 2.0)
        } else {
            (1e-6, 1.0)
        };
        let (xlo, xhi) = (clo / 1.5, chi * 1.5);
        let mut chart = ChartBuilder::on(area)
            .caption(title, (FONT, style::CAPTION))
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(90)
            .build_cartesian_2d(style::log_axis(xlo..xhi), style::log_axis(ylo..yhi))?;
        style::mesh(
            &mut chart,
            "cost: μs per particle and collision",
            &format!("{title}   (labels: K)"),
        )?;
        for (i, (f, pts, band)) in series.iter().enumerate() {
            let color = style::e_color(i);
            let label = label_of(f);
            let clip = |v: f64| v.clamp(ylo, yhi);
            chart
                .draw_series(LineSeries::new(
                    pts.iter().map(|q| (q.1, clip(q.2))),
                    color.stroke_width(1),
                ))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
                });
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(xlo, *band), (xhi, *band)],
                    6,
                    4,
                    color.stroke_width(1),
                ))?
                .label(format!("study error, e = {}", style::fmt_e(f.e)))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(1))
                });
            for &(k, x, v, err) in pts {
                let at = (x, clip(v));
                chart.draw_series(std::iter::once(Circle::new(at, 5, color.filled())))?;
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(x, clip(v - err)), (x, clip(v + err))],
                    color.stroke_width(1),
                )))?;
                chart.draw_series(std::iter::once(Text::new(
                    format!(" {k}"),
                    at,
                    (FONT, LEGEND - 4),
                )))?;
            }
        }
        style::legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    }
    Ok(())
}
