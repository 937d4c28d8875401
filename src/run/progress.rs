//! The progress report of `granular run`: a terminal progress bar (indicatif, feature `cli`)
//! or, without a terminal, a status line every 30 s on stderr; nothing under `quiet`. It is
//! fed by an observer of each task ([`ProgressObserver`]) and by the relaxations, and lives
//! beside the run's context, not in it: a run in memory has none.

use std::sync::Mutex;
use std::time::Instant;

use anyhow::Result;

use super::observe::{Flow, Observer};
use super::protocol::TaskDriver;

/// The terminal's progress bar (indicatif, with the `cli` feature).
#[cfg(feature = "cli")]
type Bar = indicatif::ProgressBar;

/// Without the `cli` feature there is no progress bar, only the status lines.
#[cfg(not(feature = "cli"))]
enum Bar {}

#[cfg(not(feature = "cli"))]
impl Bar {
    fn set_position(&self, _: u64) {
        match *self {}
    }
    fn set_message(&self, _: String) {
        match *self {}
    }
    fn finish_and_clear(&self) {
        match *self {}
    }
}

/// A bar for `total` tau of progress (None without the `cli` feature).
fn new_bar(total: f64) -> Option<Bar> {
    #[cfg(feature = "cli")]
    {
        let bar = indicatif::ProgressBar::new((total * 100.0) as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {percent}% tau, {msg} eta {eta}",
            )
            .expect("template")
            .progress_chars("=> "),
        );
        Some(bar)
    }
    #[cfg(not(feature = "cli"))]
    {
        let _ = total;
        None
    }
}

/// The progress of a run's tasks in tau, shared by the tasks (behind a lock).
pub(crate) struct RunProgress(Mutex<Report>);

struct Report {
    quiet: bool,
    done: f64,
    total: f64,
    bar: Option<Bar>,
    started: Instant,
    last_line: Instant,
}

impl RunProgress {
    /// The report of `tasks` tasks of `scene` (each seed's relaxation counted once).
    pub(crate) fn new(scene: &crate::scene::Scene, tasks: usize, quiet: bool) -> Self {
        let seeds = scene.seeds.count as f64;
        let total = tasks as f64 * scene.run.tau + seeds.min(tasks as f64) * scene.relaxation.tau;
        let bar = (!quiet && console_is_terminal())
            .then(|| new_bar(total))
            .flatten();
        Self(Mutex::new(Report {
            quiet,
            done: 0.0,
            total,
            bar,
            started: Instant::now(),
            last_line: Instant::now(),
        }))
    }

    /// Report `dtau` collisions per particle of progress.
    pub(crate) fn add(&self, dtau: f64) {
        let mut p = self.0.lock().expect("progress lock");
        p.done += dtau;
        let frac = (p.done / p.total).min(1.0);
        if let Some(bar) = &p.bar {
            bar.set_position((p.done * 100.0) as u64);
            bar.set_message(format!(
                "{:.0} tau/s",
                p.done / p.started.elapsed().as_secs_f64().max(1e-9)
            ));
        } else if !p.quiet && p.last_line.elapsed().as_secs_f64() >= 30.0 {
            let el = p.started.elapsed().as_secs_f64();
            let eta = if frac > 0.0 {
                el * (1.0 - frac) / frac
            } else {
                f64::NAN
            };
            eprintln!(
                "progress: {:.1}% of tau after {el:.0} s, eta {eta:.0} s",
                100.0 * frac
            );
            p.last_line = Instant::now();
        }
    }

    /// Clear the bar.
    pub(crate) fn finish(&self) {
        if let Some(bar) = &self.0.lock().expect("progress lock").bar {
            bar.finish_and_clear();
        }
    }
}

fn console_is_terminal() -> bool {
    use std::io::IsTerminal;
    std::io::stderr().is_terminal()
}

/// The run's progress bar or status line: each step's collisions per particle.
pub(crate) struct ProgressObserver<'p> {
    progress: &'p RunProgress,
    last_tau: f64,
}

impl<'p> ProgressObserver<'p> {
    /// For a task now at `tau`.
    pub(crate) fn new(progress: &'p RunProgress, tau: f64) -> Self {
        Self {
            progress,
            last_tau: tau,
        }
    }
}

impl Observer for ProgressObserver<'_> {
    fn on_step(&mut self, task: &TaskDriver) -> Result<Flow> {
        let tau = task.state().tau();
        self.progress.add(tau - self.last_tau);
        self.last_tau = tau;
        Ok(Flow::Continue)
    }
}
