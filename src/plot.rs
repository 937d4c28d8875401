//! Figures of a run directory, drawn from its aggregated files.
//!
//! [`plot_run_dir`] reads `timeseries.csv` (required), `vdf.csv` and `summary.json` (optional)
//! and writes into `dir/figures/`, each figure as PNG and SVG:
//!
//! | name | content |
//! |---|---|
//! | `temperature_semilog` | T(τ)/T(0) against τ, log y, with Haff's law (the study's fig. 1) |
//! | `temperature_loglog` | the same on log-log axes with the steady state T_ss/T(0) (fig. 2) |
//! | `vdf_e{E}` | f(v_x) against the Maxwellian, linear and log y, one file per e (fig. 3) |
//! | `sonine_vs_tau` | a2..a5 against τ, one panel per e (fig. 4) |
//! | `sonine_vs_e` | steady-state a2..a5 against e with white-noise and HCS theory |
//! | `tss_vs_e` | steady-state T against e with the energy balance, and the relative deviation |
//!
//! A free-cooling run (every `T_ss` in `summary.json` null) gets the two temperature figures and
//! `sonine_vs_tau` against the homogeneous cooling state's theory;
//! without `vdf.csv` or `summary.json` the figures that need them are left out. Text is drawn with
//! the bundled DejaVu Sans (`assets/DejaVuSans.ttf`), so no system font library is needed; SVG
//! files name the `sans-serif` family and leave the font to the viewer.

mod accuracy;
mod data;
mod density;
mod figures;
mod pareto;
mod snapshot;
mod sonine;
mod style;

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{Context, Result, ensure};
use plotters::coord::Shift;
use plotters::prelude::*;

use data::RunData;

/// A plotters backend whose errors can travel in an [`anyhow::Error`].
trait Backend: DrawingBackend<ErrorType: 'static> {}
impl<T: DrawingBackend<ErrorType: 'static>> Backend for T {}

/// The bundled font, DejaVu Sans (licence: `assets/README.md`).
static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

fn register_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(style::FONT, FontStyle::Normal, FONT_BYTES).is_ok()
    });
    ensure!(ok, "the bundled font assets/DejaVuSans.ttf does not parse");
    Ok(())
}

/// One figure and what it is drawn from.
enum Figure<'a> {
    Temperature {
        run: &'a RunData,
        log_tau: bool,
    },
    Vdf {
        run: &'a RunData,
        index: usize,
    },
    /// A run's a_k(tau), and another run's beside it (`granular plot --beside`).
    SonineTau(&'a RunData, Option<&'a RunData>),
    SonineE(&'a data::Summary),
    Tss(&'a data::Summary),
    Accuracy(&'a [crate::formats::bench::AccuracyRow]),
    AccuracyN(&'a [crate::formats::bench::AccuracyRow]),
    Pareto(&'a [crate::formats::bench::AccuracyRow]),
    Density(&'a [crate::formats::density::DensityRow]),
}

impl Figure<'_> {
    fn size(&self) -> (u32, u32) {
        let (w, h) = style::PANEL;
        match self {
            Figure::Temperature { .. } => (w, h),
            Figure::Vdf { .. }
            | Figure::Tss(_)
            | Figure::Accuracy(_)
            | Figure::AccuracyN(_)
            | Figure::Pareto(_) => (2 * w, h + 40),
            Figure::SonineTau(run, _) => {
                let (rows, cols) = sonine::grid(sonine::tau_panels(run).len());
                (cols as u32 * w, rows as u32 * h + 90)
            }
            Figure::SonineE(_) => (2 * w, 2 * h + 90),
            Figure::Density(_) => (3 * w, h + 70),
        }
    }

    fn draw<DB: Backend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        match self {
            Figure::Temperature { run, log_tau } => figures::temperature(root, run, *log_tau),
            Figure::Vdf { run, index } => figures::vdf(root, run, *index),
            Figure::SonineTau(run, beside) => sonine::vs_tau(root, run, *beside),
            Figure::SonineE(summary) => sonine::vs_e(root, summary),
            Figure::Tss(summary) => sonine::tss_vs_e(root, summary),
            Figure::Accuracy(rows) => accuracy::draw(root, rows),
            Figure::AccuracyN(rows) => accuracy::draw_n(root, rows),
            Figure::Pareto(rows) => pareto::draw(root, rows),
            Figure::Density(rows) => density::draw(root, rows),
        }
    }
}

/// Draws every figure that the files of the run directory `dir` support into `dir/figures/`
/// (created if needed), each as `NAME.png` and `NAME.svg`, and returns the paths written.
///
/// Each file is written to a temporary file in `dir/figures/` and renamed into place, so a reader
/// never sees a partial figure. Errors name the file (and, for parse errors, the line).
pub fn plot_run_dir(dir: &Path) -> Result<Vec<PathBuf>> {
    plot_run_dir_beside(dir, None)
}

/// [`plot_run_dir`], with the a_k(tau) of the run in `beside` (another run directory: the same
/// scene under the other method, say) drawn in `sonine_vs_tau` beside this run's, panel by
/// panel for the values of e both have.
pub fn plot_run_dir_beside(dir: &Path, beside: Option<&Path>) -> Result<Vec<PathBuf>> {
    register_font()?;
    let run = data::load(dir)?;
    let other = beside.map(data::load).transpose()?;
    let out = dir.join("figures");
    fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut written = Vec::new();
    for (name, figure) in figure_list(&run, other.as_ref()) {
        written.extend(write_figure(&out, &name, &figure)?);
    }
    Ok(written)
}

/// The figures of `granular bench accuracy` into `dir`, each as PNG and SVG: `accuracy` (bias of
/// T_ss and a2 against dt, with the fit), `accuracy_pareto` (|bias| against the cost per particle
/// and collision, the Pareto curve, labelled with K) and, when the rows hold an N sweep,
/// `accuracy_n` (T_ss and a2 against N).
pub fn plot_accuracy(
    dir: &Path,
    rows: &[crate::formats::bench::AccuracyRow],
) -> Result<Vec<PathBuf>> {
    register_font()?;
    let mut files = write_figure(dir, "accuracy", &Figure::Accuracy(rows))?.to_vec();
    files.extend(write_figure(dir, "accuracy_pareto", &Figure::Pareto(rows))?);
    if accuracy::has_n_sweep(rows) {
        files.extend(write_figure(dir, "accuracy_n", &Figure::AccuracyN(rows))?);
    }
    Ok(files)
}

/// The figure of `granular bench density` into `dir`, as PNG and SVG: `density` (a2, a3 and
/// T_ss / T_enskog - 1 against n with the n -> 0 fits, the DSMC and the hierarchy at n = 0).
pub fn plot_density(
    dir: &Path,
    rows: &[crate::formats::density::DensityRow],
) -> Result<Vec<PathBuf>> {
    register_font()?;
    Ok(write_figure(dir, "density", &Figure::Density(rows))?.to_vec())
}

/// Draws a slice of the XYZ snapshot `file` (`.xyz` or `.xyz.gz`, as written by
/// [`crate::snapshot::write_xyz`]) to `out`: the particles with |z − L/2| < `thickness` / 2
/// projected on x-y as discs of diameter 1, coloured by speed (viridis up to the slice's 99th
/// percentile, with a colour bar). PNG, or SVG when `out` ends in `.svg`;
/// written atomically. Returns the number of particles drawn.
pub fn plot_snapshot(file: &Path, out: &Path, thickness: f64) -> Result<usize> {
    register_font()?;
    let frame = crate::snapshot::read_xyz(file)?;
    let context = || format!("drawing the slice of {}", file.display());
    let (w, h) = snapshot::SIZE;
    let bytes = if out.extension().is_some_and(|e| e == "svg") {
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
            root.fill(&WHITE)?;
            snapshot::draw(&root, &frame, thickness).with_context(context)?;
            root.present()?;
        }
        svg.into_bytes()
    } else {
        let mut rgb = vec![255u8; w as usize * h as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
            root.fill(&WHITE)?;
            snapshot::draw(&root, &frame, thickness).with_context(context)?;
            root.present()?;
        }
        encode_png(&rgb, w, h)?
    };
    write_atomic(out, &bytes)?;
    Ok(snapshot::slab(&frame, thickness).len())
}

/// The figures that the data support, with their file names (without extension).
fn figure_list<'a>(run: &'a RunData, beside: Option<&'a RunData>) -> Vec<(String, Figure<'a>)> {
    let mut list = vec![(
        "temperature_semilog".to_string(),
        Figure::Temperature {
            run,
            log_tau: false,
        },
    )];
    if figures::has_positive_tau(run) {
        list.push((
            "temperature_loglog".into(),
            Figure::Temperature { run, log_tau: true },
        ));
    }
    if run.summary.as_ref().is_some_and(|s| s.free_cooling()) {
        // The homogeneous cooling state's a_k(tau) against its theory; no steady state.
        if !sonine::tau_panels(run).is_empty() {
            list.push(("sonine_vs_tau".into(), Figure::SonineTau(run, beside)));
        }
        return list;
    }
    for (index, vdf) in run.vdf.iter().enumerate() {
        if vdf.rows.iter().any(|r| r.f.is_finite()) {
            list.push((
                format!("vdf_e{}", style::fmt_e(vdf.e)),
                Figure::Vdf { run, index },
            ));
        }
    }
    if !sonine::tau_panels(run).is_empty() {
        list.push(("sonine_vs_tau".into(), Figure::SonineTau(run, beside)));
    }
    if let Some(summary) = &run.summary {
        if summary
            .runs
            .iter()
            .any(|r| (2..=5).any(|k| r.a_k(k).is_some()))
        {
            list.push(("sonine_vs_e".into(), Figure::SonineE(summary)));
        }
        if summary
            .runs
            .iter()
            .any(|r| r.t_ss.is_some_and(f64::is_finite))
        {
            list.push(("tss_vs_e".into(), Figure::Tss(summary)));
        }
    }
    list
}

/// Renders `figure` as PNG and SVG into `out`, returning both paths.
fn write_figure(out: &Path, name: &str, figure: &Figure) -> Result<[PathBuf; 2]> {
    let context = || format!("drawing figure {name}");
    let (w, h) = figure.size();
    let mut rgb = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        figure.draw(&root).with_context(context)?;
        root.present()?;
    }
    let png_path = out.join(format!("{name}.png"));
    write_atomic(&png_path, &encode_png(&rgb, w, h)?)?;

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        figure.draw(&root).with_context(context)?;
        root.present()?;
    }
    let svg_path = out.join(format!("{name}.svg"));
    write_atomic(&svg_path, svg.as_bytes())?;
    Ok([png_path, svg_path])
}

fn encode_png(rgb: &[u8], w: u32, h: u32) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(bytes)
}

use crate::formats::files::write_atomic;
