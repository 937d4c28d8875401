//! A slice of a particle snapshot: the particles with |z − L/2| < thickness / 2, projected on
//! x-y as discs of diameter σ = 1, coloured by speed (viridis, up to the slice's 99th percentile
//! so that one fast grain does not wash out the rest), with a colour bar.

use anyhow::{Result, ensure};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::Backend;
use super::style::{self, FONT};
use crate::snapshot::Frame;

/// Size of the figure in pixels: the square map and the colour bar beside it.
pub const SIZE: (u32, u32) = (860, 760);
const MAP_WIDTH: u32 = 740;

/// The particles of the slab |z − L/2| < thickness / 2 as (x, y, speed), in id order.
pub fn slab(frame: &Frame, thickness: f64) -> Vec<(f64, f64, f64)> {
    let mid = 0.5 * frame.box_length;
    frame
        .pos
        .iter()
        .zip(&frame.vel)
        .filter(|(x, _)| (x[2] - mid).abs() < 0.5 * thickness)
        .map(|(x, v)| (x[0], x[1], (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()))
        .collect()
}

/// Viridis at `t` in [0, 1] (five anchors, linear between them).
fn viridis(t: f64) -> RGBColor {
    const ANCHORS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let s = t * (ANCHORS.len() - 1) as f64;
    let i = (s.floor() as usize).min(ANCHORS.len() - 2);
    let f = s - i as f64;
    let (a, b) = (ANCHORS[i], ANCHORS[i + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The top of the colour scale: the 99th percentile of the speeds (1 if there are none).
fn speed_scale(particles: &[(f64, f64, f64)]) -> f64 {
    let mut v: Vec<f64> = particles.iter().map(|p| p.2).collect();
    v.sort_by(f64::total_cmp);
    match v.get(((v.len() as f64 * 0.99) as usize).min(v.len().saturating_sub(1))) {
        Some(&s) if s > 0.0 && s.is_finite() => s,
        _ => 1.0,
    }
}

/// Draws the slice of `frame` into `root` (of size [`SIZE`]).
pub fn draw<DB: Backend>(
    root: &DrawingArea<DB, Shift>,
    frame: &Frame,
    thickness: f64,
) -> Result<()> {
    ensure!(
        thickness > 0.0,
        "slice thickness {thickness} must be positive"
    );
    let l = frame.box_length;
    let particles = slab(frame, thickness);
    let vmax = speed_scale(&particles);
    let (map, bar) = root.split_horizontally(MAP_WIDTH);
    let caption = format!(
        "e = {}, τ = {:.1}: {} of {} particles with |z − L/2| < {}",
        style::fmt_e(frame.info.restitution),
        frame.info.tau,
        particles.len(),
        frame.pos.len(),
        0.5 * thickness
    );
    let mut chart = ChartBuilder::on(&map)
        .caption(caption, (FONT, style::DESC))
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..l, 0.0..l)?;
    style::mesh(&mut chart, "x / σ", "y / σ")?;
    let (w, _) = chart.plotting_area().dim_in_pixel();
    let radius = (0.5 * w as f64 / l).max(1.5).round() as i32;
    chart.draw_series(
        particles
            .iter()
            .map(|&(x, y, s)| Circle::new((x, y), radius, viridis(s / vmax).filled())),
    )?;
    chart.draw_series(
        particles
            .iter()
            .map(|&(x, y, _)| Circle::new((x, y), radius, BLACK.mix(0.35).stroke_width(1))),
    )?;

    let mut scale = ChartBuilder::on(&bar)
        .margin_top(60)
        .margin_bottom(62)
        .margin_right(8)
        .right_y_label_area_size(62)
        .build_cartesian_2d(0.0..1.0, 0.0..vmax)?;
    scale
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc("|v|")
        .axis_desc_style((FONT, style::DESC))
        .label_style((FONT, style::TICK))
        .y_label_formatter(&style::tick)
        .draw()?;
    let steps = 100;
    scale.draw_series((0..steps).map(|i| {
        let (a, b) = (i as f64 / steps as f64, (i + 1) as f64 / steps as f64);
        Rectangle::new(
            [(0.0, a * vmax), (1.0, b * vmax)],
            viridis(0.5 * (a + b)).filled(),
        )
    }))?;
    Ok(())
}
