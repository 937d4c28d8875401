//! Shared look of the figures: colours, fonts, tick labels, axis ranges, markers and legends.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::coord::combinators::{BindKeyPoints, LogCoord, WithKeyPoints};
use plotters::coord::ranged1d::ValueFormatter;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Font family name under which the bundled DejaVu Sans is registered.
pub const FONT: &str = "sans-serif";
/// Size of one panel in pixels.
pub const PANEL: (u32, u32) = (900, 600);
/// Caption, axis-description and tick-label font sizes.
pub const CAPTION: u32 = 26;
pub const DESC: u32 = 22;
pub const TICK: u32 = 18;
pub const LEGEND: u32 = 18;

/// One colour per e (Tableau 10), cycled past eight.
const E_COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// Colours of a2, a3, a4, a5.
pub const A_COLORS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];
/// Colours of the simulation, white-noise theory and HCS theory in the comparison figures.
pub const SIM: RGBColor = RGBColor(20, 20, 20);
pub const WHITE_NOISE: RGBColor = RGBColor(214, 39, 40);
pub const HCS: RGBColor = RGBColor(31, 119, 180);
pub const GREY: RGBColor = RGBColor(90, 90, 90);

/// The colour of the i-th e.
pub fn e_color(i: usize) -> RGBColor {
    E_COLORS[i % E_COLORS.len()]
}

/// `a₂`..`a₅` for k = 2..5.
pub fn a_name(k: usize) -> &'static str {
    ["a₂", "a₃", "a₄", "a₅"][k - 2]
}

/// e for labels and file names: two decimals, more only when needed (`0.80`, `0.875`).
pub fn fmt_e(e: f64) -> String {
    (2..=6)
        .map(|p| format!("{e:.p$}"))
        .find(|s| (s.parse::<f64>().unwrap_or(f64::NAN) - e).abs() < 1e-9)
        .unwrap_or_else(|| format!("{e}"))
}

/// A tick label: plain decimals between 1e-3 and 1e5, otherwise `1e-5` style.
pub fn tick(v: &f64) -> String {
    let v = *v;
    let a = v.abs();
    // Linear axes put "zero" at round-off distance from 0.
    if a < 1e-12 {
        return "0".into();
    }
    if (1e-3..1e5).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
        let s = format!("{v:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        let s = format!("{v:.1e}");
        s.replace(".0e", "e")
    }
}

/// A number with its error for captions: `-0.00946 ± 0.00012`.
pub fn fmt_pm(v: f64, err: f64) -> String {
    if err > 0.0 && err.is_finite() {
        format!("{v:.5} ± {err:.5}")
    } else {
        format!("{v:.5}")
    }
}

/// Draws the axes, grid and labels of `chart`.
pub fn mesh<DB: super::Backend, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    x_desc: &str,
    y_desc: &str,
) -> anyhow::Result<()>
where
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(10)
        .y_labels(12)
        .axis_desc_style((FONT, DESC))
        .label_style((FONT, TICK))
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .bold_line_style(BLACK.mix(0.15))
        .light_line_style(BLACK.mix(0.04))
        .draw()?;
    Ok(())
}

/// Draws the series labels of `chart` in a box at `position`.
pub fn legend<'a, DB: super::Backend + 'a, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    position: SeriesLabelPosition,
) -> anyhow::Result<()>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    chart
        .configure_series_labels()
        .label_font((FONT, LEGEND))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .position(position)
        .draw()?;
    Ok(())
}

/// Running bounds of the finite values (and, separately, the positive ones) added.
#[derive(Debug, Clone, Copy)]
pub struct Bounds {
    lo: f64,
    hi: f64,
    pos_lo: f64,
    pos_hi: f64,
}

impl Default for Bounds {
    fn default() -> Self {
        Self {
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
            pos_lo: f64::INFINITY,
            pos_hi: f64::NEG_INFINITY,
        }
    }
}

impl Bounds {
    /// Takes one value into account (non-finite values are ignored).
    pub fn add(&mut self, v: f64) {
        if v.is_finite() {
            self.lo = self.lo.min(v);
            self.hi = self.hi.max(v);
            if v > 0.0 {
                self.pos_lo = self.pos_lo.min(v);
                self.pos_hi = self.pos_hi.max(v);
            }
        }
    }

    /// Takes v and v +- err into account.
    pub fn add_err(&mut self, v: f64, err: f64) {
        self.add(v);
        if err.is_finite() {
            self.add(v - err);
            self.add(v + err);
        }
    }

    /// Whether any finite value was added.
    pub fn is_empty(&self) -> bool {
        self.lo > self.hi
    }

    /// The linear range widened by `pad` of its span on each side (unit width when degenerate).
    pub fn linear(&self, pad: f64) -> Range<f64> {
        if self.is_empty() {
            return 0.0..1.0;
        }
        let span = self.hi - self.lo;
        let span = if span > 0.0 {
            span
        } else {
            self.hi.abs().max(1e-3)
        };
        self.lo - pad * span..self.hi + pad * span
    }

    /// The range of the positive values, widened by the factor `pad` (a decade when degenerate).
    pub fn log(&self, pad: f64) -> Range<f64> {
        if self.pos_lo > self.pos_hi {
            return 0.1..1.0;
        }
        let (lo, hi) = if self.pos_hi / self.pos_lo < 1.5 {
            (self.pos_lo / 3.0, self.pos_hi * 3.0)
        } else {
            (self.pos_lo, self.pos_hi)
        };
        lo / pad..hi * pad
    }
}

/// A log axis over `range` with labelled ticks at powers of ten (at most 12), or at 1, 2, 5 or
/// every digit times a power of ten when the range spans too few decades for four labels.
pub fn log_axis(range: Range<f64>) -> WithKeyPoints<LogCoord<f64>> {
    let (lo, hi) = (range.start, range.end);
    let ticks = |mantissas: &[f64]| -> Vec<f64> {
        let (d0, d1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
        (d0..=d1)
            .flat_map(|d| mantissas.iter().map(move |m| m * 10f64.powi(d)))
            .filter(|v| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9))
            .collect()
    };
    let digits = ticks(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
    let powers = ticks(&[1.0]);
    let bold = if powers.len() >= 4 {
        let step = powers.len().div_ceil(12);
        powers.iter().copied().step_by(step).collect()
    } else {
        let some = ticks(&[1.0, 2.0, 5.0]);
        if some.len() >= 4 {
            some
        } else {
            digits.clone()
        }
    };
    let light = if digits.len() <= 120 { digits } else { powers };
    range
        .log_scale()
        .with_key_points(bold)
        .with_light_points(light)
}

/// `n` points evenly spaced from `a` to `b`.
pub fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| a + (b - a) * i as f64 / (n - 1).max(1) as f64)
        .collect()
}

/// `n` points evenly spaced in log from `a` to `b` (both positive).
pub fn logspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    linspace(a.ln(), b.ln(), n)
        .into_iter()
        .map(f64::exp)
        .collect()
}

/// The outline of an error band through (x, lo, hi), lower edges clamped to `floor`.
pub fn band(points: &[(f64, f64, f64)], floor: f64) -> Vec<(f64, f64)> {
    let mut outline: Vec<(f64, f64)> = points.iter().map(|&(x, _, hi)| (x, hi)).collect();
    outline.extend(points.iter().rev().map(|&(x, lo, _)| (x, lo.max(floor))));
    outline
}

/// Keeps at most `max` evenly spread items (for markers on long series).
pub fn thin<T: Copy>(items: &[T], max: usize) -> Vec<T> {
    let step = items.len().div_ceil(max.max(1)).max(1);
    items.iter().step_by(step).copied().collect()
}

/// Marker shapes used in the figures and the legends.
#[derive(Debug, Clone, Copy)]
pub enum Marker {
    /// Filled circle.
    Dot,
}

/// What a legend entry shows.
#[derive(Debug, Clone, Copy)]
pub enum Key {
    /// A line, solid or dashed.
    Line(RGBColor, bool),
    /// A marker with a vertical error bar.
    ErrorMarker(RGBColor),
}

/// Draws `marker` at the pixel (x, y) of `area`.
pub fn draw_marker<DB: super::Backend>(
    area: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    marker: Marker,
    color: RGBColor,
) -> anyhow::Result<()> {
    match marker {
        Marker::Dot => area.draw(&Circle::new((x, y), 5, color.filled()))?,
    }
    Ok(())
}

/// A one-row legend centred in `area` (a strip above the panels).
pub fn legend_strip<DB: super::Backend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(Key, String)],
) -> anyhow::Result<()> {
    let font: TextStyle = (FONT, LEGEND).into_font().into();
    let (sample, gap, space) = (36, 8, 32);
    let widths = entries
        .iter()
        .map(|(_, label)| Ok(area.estimate_text_size(label, &font)?.0 as i32))
        .collect::<anyhow::Result<Vec<i32>>>()?;
    let total: i32 =
        widths.iter().map(|w| sample + gap + w).sum::<i32>() + space * (entries.len() as i32 - 1);
    let (w, h) = area.dim_in_pixel();
    let mut x = ((w as i32 - total) / 2).max(4);
    let y = h as i32 / 2;
    let text_style = font.color(&BLACK).pos(Pos::new(HPos::Left, VPos::Center));
    for ((key, label), width) in entries.iter().zip(widths) {
        let mid = (x + sample / 2, y);
        match *key {
            Key::Line(c, false) => {
                area.draw(&PathElement::new(
                    vec![(x, y), (x + sample, y)],
                    c.stroke_width(3),
                ))?;
            }
            Key::Line(c, true) => {
                area.draw(&DashedPathElement::new(
                    vec![(x, y), (x + sample, y)],
                    8,
                    5,
                    c.stroke_width(3),
                ))?;
            }
            Key::ErrorMarker(c) => {
                area.draw(&PathElement::new(
                    vec![(mid.0, y - 10), (mid.0, y + 10)],
                    c.stroke_width(2),
                ))?;
                draw_marker(area, mid, Marker::Dot, c)?;
            }
        }
        area.draw(&Text::new(
            label.clone(),
            (x + sample + gap, y),
            text_style.clone(),
        ))?;
        x += sample + gap + width + space;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels() {
        assert_eq!(fmt_e(0.8), "0.80");
        assert_eq!(fmt_e(0.875), "0.875");
        assert_eq!(tick(&0.0), "0");
        assert_eq!(tick(&2.2e-19), "0");
        assert_eq!(tick(&200.0), "200");
        assert_eq!(tick(&0.05), "0.05");
        assert_eq!(tick(&1e-5), "1e-5");
        assert_eq!(tick(&-0.0125), "-0.0125");
        assert_eq!(a_name(3), "a₃");
    }

    #[test]
    fn log_ticks() {
        let ticks = |a: f64, b: f64| log_axis(a..b).bold_points().to_vec();
        assert_eq!(ticks(1e-11, 2.0).len(), 12);
        assert_eq!(ticks(1e-40, 2.0).len(), 11);
        assert_eq!(ticks(0.05, 2.0), vec![0.05, 0.1, 0.2, 0.5, 1.0, 2.0]);
        assert_eq!(ticks(0.55, 1.3).len(), 5);
    }

    #[test]
    fn bounds() {
        let mut b = Bounds::default();
        assert!(b.is_empty());
        b.add_err(1.0, 0.5);
        b.add(f64::NAN);
        b.add(-1.0);
        assert_eq!(b.linear(0.0), -1.0..1.5);
        let r = b.log(1.0);
        assert_eq!(r, 0.5..1.5);
        assert_eq!(band(&[(0.0, -1.0, 1.0), (1.0, 0.5, 2.0)], 0.0).len(), 4);
        assert_eq!(thin(&[1, 2, 3, 4, 5], 2), vec![1, 4]);
    }
}
