//! The figure of `granular bench density`: a2(n), a3(n) and T_ss / T_enskog(n) - 1 of the MD
//! with their standard errors, the n -> 0 fit with its intercept's error, the DSMC value
//! (triangles) and the hierarchy's (dashed) drawn at n = 0.

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::Backend;
use super::style::{self, Bounds, FONT, Key};
use crate::formats::density::{DensityFit, DensityRow, Extrapolation, Observables};
use crate::statistics::density::{fit_series, observables};

/// Which observable a panel shows: its title, the value of a row or fit (T as a percentage).
struct Panel {
    title: &'static str,
    get: fn(&Observables) -> [f64; 2],
    fit: fn(&DensityFit) -> &Extrapolation,
    /// Scale and offset of the drawn value: y = scale (x - offset).
    scale: f64,
    offset: f64,
}

const PANELS: [Panel; 3] = [
    Panel {
        title: "a₂",
        get: |o| o.a2,
        fit: |f| &f.a2,
        scale: 1.0,
        offset: 0.0,
    },
    Panel {
        title: "a₃",
        get: |o| o.a3,
        fit: |f| &f.a3,
        scale: 1.0,
        offset: 0.0,
    },
    Panel {
        title: "T_ss / T_Enskog - 1  (%)",
        get: |o| o.t_ratio,
        fit: |f| &f.t_ratio,
        scale: 100.0,
        offset: 1.0,
    },
];

/// A legend strip, then one panel per observable side by side, one colour per e.
pub fn draw<DB: Backend>(root: &DrawingArea<DB, Shift>, rows: &[DensityRow]) -> Result<()> {
    let fits = fit_series(rows);
    let (strip, body) = root.split_vertically(70);
    let mut entries: Vec<(Key, String)> = fits
        .iter()
        .enumerate()
        .map(|(i, f)| {
            (
                Key::ErrorMarker(style::e_color(i)),
                format!("MD, e = {} (○: the larger N)", style::fmt_e(f.e)),
            )
        })
        .collect();
    entries.push((
        Key::Line(style::GREY, false),
        "fit, extrapolated to n → 0".into(),
    ));
    entries.push((
        Key::ErrorMarker(style::SIM),
        "▲ DSMC (Boltzmann), at n = 0".into(),
    ));
    entries.push((Key::Line(style::GREY, true), "hierarchy K = 8".into()));
    style::legend_strip(&strip, &entries)?;
    let n_max = rows
        .iter()
        .filter(|r| r.method == "md")
        .map(|r| r.density)
        .fold(0.0, f64::max)
        .max(1e-3);
    let (xlo, xhi) = (-0.06 * n_max, 1.05 * n_max);
    for (area, panel) in body.split_evenly((1, 3)).iter().zip(&PANELS) {
        let y = |v: [f64; 2]| [panel.scale * (v[0] - panel.offset), panel.scale * v[1]];
        let mut bounds = Bounds::default();
        for r in rows {
            let v = y((panel.get)(&observables(r)));
            bounds.add_err(v[0], v[1]);
        }
        for f in &fits {
            bounds.add_err(y((panel.fit)(f).x0)[0], y((panel.fit)(f).x0)[1]);
            bounds.add(y((panel.get)(&f.hierarchy))[0]);
        }
        let mut chart = ChartBuilder::on(area)
            .caption(panel.title, (FONT, style::CAPTION))
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(90)
            .build_cartesian_2d(xlo..xhi, bounds.linear(0.08))?;
        style::mesh(&mut chart, "number density n", panel.title)?;
        for (i, f) in fits.iter().enumerate() {
            let color = style::e_color(i);
            let fit = (panel.fit)(f);
            let curve: Vec<(f64, f64)> = style::linspace(0.0, n_max, 60)
                .into_iter()
                .map(|n| (n, y([fit.at(n), 0.0])[0]))
                .collect();
            chart.draw_series(LineSeries::new(curve, color.stroke_width(2)))?;
            let x0 = y(fit.x0);
            error_bar(&mut chart, 0.0, x0, color, 3)?;
            let h = y((panel.get)(&f.hierarchy))[0];
            chart.draw_series(DashedLineSeries::new(
                vec![(xlo, h), (0.25 * n_max, h)],
                8,
                5,
                color.stroke_width(2),
            ))?;
            if let Some(d) = &f.dsmc {
                let v = y((panel.get)(d));
                let x = -0.03 * n_max;
                error_bar(&mut chart, x, v, color, 2)?;
                chart.draw_series(std::iter::once(TriangleMarker::new(
                    (x, v[0]),
                    8,
                    color.filled(),
                )))?;
            }
            let md: Vec<&DensityRow> = rows
                .iter()
                .filter(|r| r.method == "md" && (r.e - f.e).abs() < 1e-9)
                .collect();
            for r in &md {
                let v = y((panel.get)(&observables(r)));
                let larger = md
                    .iter()
                    .any(|s| (s.density - r.density).abs() < 1e-12 && s.n < r.n);
                error_bar(&mut chart, r.density, v, color, 1)?;
                let style = if larger {
                    color.stroke_width(2)
                } else {
                    color.filled()
                };
                chart.draw_series(std::iter::once(Circle::new((r.density, v[0]), 5, style)))?;
            }
        }
    }
    Ok(())
}

/// A vertical bar v[0] +- v[1] at x.
fn error_bar<DB: Backend, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    x: f64,
    v: [f64; 2],
    color: RGBColor,
    width: u32,
) -> Result<()>
where
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>,
{
    if v[1].is_finite() && v[1] > 0.0 {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(x, v[0] - v[1]), (x, v[0] + v[1])],
            color.stroke_width(width),
        )))?;
    }
    Ok(())
}
