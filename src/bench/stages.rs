//! `granular bench stages`: per-step time of kick, COM reset, moments and the fused step on
//! the CPU (private rayon pools of given sizes) and on the GPU, with and without host-device
//! transfers, one JSON line per [`BenchRow`]. The timing itself is `stages::bench`'s (which
//! `Backend::Auto` uses too).

use anyhow::Result;

pub use crate::formats::bench::BenchRow;
use crate::stages::bench::{
    bench_kick, median_seconds, step_download_bytes, step_upload_bytes, test_state,
};
use crate::stages::gpu::{GpuOptions, GpuStages, StageKind};
use crate::stages::{CpuStages, Stages};

/// Result of [`run`]: the rows and notes (e.g. why GPU rows are missing).
#[derive(Clone, Debug, Default)]
pub struct BenchReport {
    /// Measurements, CPU rows first.
    pub rows: Vec<BenchRow>,
    /// Human-readable remarks.
    pub notes: Vec<String>,
}

/// Default sizes of the study-scale benchmark: N = 1e4, 1e5, 5e5 (the study), 2e6.
pub const DEFAULT_NS: [usize; 4] = [10_000, 100_000, 500_000, 2_000_000];

/// Time the trait calls of `s` at size `n`: each stage, the sampling step, the plain step.
fn trait_rows(
    s: &mut dyn Stages,
    n: usize,
    backend: &str,
    threads: usize,
) -> Result<Vec<BenchRow>> {
    let (mut vel, ids) = test_state(n);
    let dev = s.describe();
    let mut step = 0u64;
    let mut rows = Vec::new();
    let row = |stage: &str, ms: f64| BenchRow {
        stage: stage.into(),
        backend: backend.into(),
        n,
        threads,
        ms,
        transfers: true,
        device: dev.clone(),
    };
    let t = median_seconds(|| {
        step += 1;
        s.kick(&mut vel, &ids, &bench_kick(step))
    })?;
    rows.push(row("kick", t * 1e3));
    let t = median_seconds(|| s.remove_com(&mut vel))?;
    rows.push(row("com", t * 1e3));
    let t = median_seconds(|| s.moments(&vel).map(|_| ()))?;
    rows.push(row("moments", t * 1e3));
    for (stage, want_moments) in [("step", true), ("kick+com", false)] {
        let t = median_seconds(|| {
            step += 1;
            s.step(&mut vel, &ids, Some(&bench_kick(step)), want_moments)
                .map(|_| ())
        })?;
        rows.push(row(stage, t * 1e3));
    }
    Ok(rows)
}

/// GPU rows without transfers (data resident on the device) plus upload and download alone.
fn resident_rows(g: &mut GpuStages, n: usize) -> Result<Vec<BenchRow>> {
    let (mut vel, ids) = test_state(n);
    let dev = g.describe();
    let p = bench_kick(1);
    g.upload(&vel, Some(&ids), Some(&p))?;
    let mut rows = Vec::new();
    let row = |stage: &str, transfers: bool, ms: f64| BenchRow {
        stage: stage.into(),
        backend: "gpu".into(),
        n,
        threads: 0,
        ms,
        transfers,
        device: dev.clone(),
    };
    for (name, kinds) in [
        ("kick", &[StageKind::Kick][..]),
        ("com", &[StageKind::Com][..]),
        ("moments", &[StageKind::Moments][..]),
        (
            "step",
            &[StageKind::Moments, StageKind::Kick, StageKind::Com][..],
        ),
    ] {
        let t = median_seconds(|| g.run(n, kinds, None, false).map(|_| ()))?;
        rows.push(row(name, false, t * 1e3));
    }
    let t = median_seconds(|| {
        g.upload(&vel, Some(&ids), Some(&p))?;
        g.run(n, &[], None, false).map(|_| ())
    })?;
    rows.push(row("upload", true, t * 1e3));
    let t = median_seconds(|| g.run(n, &[], Some(&mut vel), false).map(|_| ()))?;
    rows.push(row("download", true, t * 1e3));
    Ok(rows)
}

/// Benchmark every stage for each N in `ns`: CPU with each pool size in `threads`, then the GPU
/// (any adapter, software included, so that lavapipe can be measured) with and without
/// transfers. A missing GPU is a note, not an error.
pub fn run(ns: &[usize], threads: &[usize]) -> Result<BenchReport> {
    let mut rep = BenchReport::default();
    let mut gpu = match GpuStages::new(GpuOptions::default()) {
        Ok(g) => Some(g),
        Err(e) => {
            rep.notes.push(format!("no GPU rows: {e:#}"));
            None
        }
    };
    for &n in ns {
        for &t in threads {
            let mut cpu = CpuStages::new(Some(t))?;
            rep.rows.extend(trait_rows(&mut cpu, n, "cpu", t)?);
        }
        if let Some(g) = gpu.as_mut() {
            let before = g.traffic();
            rep.rows.extend(trait_rows(g, n, "gpu", 0)?);
            rep.rows.extend(resident_rows(g, n)?);
            let after = g.traffic();
            rep.notes.push(format!(
                "gpu N = {n}: {} MB up, {} MB down during the benchmark; one fused step moves {} + {} bytes",
                (after.uploaded - before.uploaded) / 1_000_000,
                (after.downloaded - before.downloaded) / 1_000_000,
                step_upload_bytes(g, n),
                step_download_bytes(g, n),
            ));
        }
    }
    Ok(rep)
}
