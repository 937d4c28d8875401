//! Criterion benchmark of the per-step stages (kick, COM reset, moments, the fused step with and
//! without moments) on the CPU (1 and 2 threads) and, if an adapter is found, the GPU with
//! transfers. N = 1e4 and 1e5 by
//! default (criterion's repetitions make 5e5 and 2e6 slow on 2 cores; `granular bench stages`
//! covers those). Set GRANULAR_BENCH_N=500000,2000000 to choose other sizes.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use granular::stages::bench::{bench_kick, test_state};
use granular::stages::gpu::{GpuOptions, GpuStages};
use granular::stages::{CpuStages, Stages};
use std::hint::black_box;

fn sizes() -> Vec<usize> {
    std::env::var("GRANULAR_BENCH_N")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![10_000, 100_000])
}

fn bench_impl(c: &mut Criterion, name: &str, s: &mut dyn Stages) {
    let mut g = c.benchmark_group(format!("stages/{name}"));
    g.sample_size(20);
    for n in sizes() {
        let (mut vel, ids) = test_state(n);
        let mut step = 0u64;
        g.bench_with_input(BenchmarkId::new("kick", n), &n, |b, _| {
            b.iter(|| {
                step += 1;
                s.kick(&mut vel, &ids, &bench_kick(step)).unwrap()
            })
        });
        g.bench_with_input(BenchmarkId::new("com", n), &n, |b, _| {
            b.iter(|| s.remove_com(&mut vel).unwrap())
        });
        g.bench_with_input(BenchmarkId::new("moments", n), &n, |b, _| {
            b.iter(|| black_box(s.moments(&vel).unwrap()))
        });
        g.bench_with_input(BenchmarkId::new("step", n), &n, |b, _| {
            b.iter(|| {
                step += 1;
                black_box(
                    s.step(&mut vel, &ids, Some(&bench_kick(step)), true)
                        .unwrap(),
                )
            })
        });
        g.bench_with_input(BenchmarkId::new("kick+com", n), &n, |b, _| {
            b.iter(|| {
                step += 1;
                s.step(&mut vel, &ids, Some(&bench_kick(step)), false)
                    .unwrap()
            })
        });
    }
    g.finish();
}

fn stages(c: &mut Criterion) {
    for t in [1, 2] {
        let mut cpu = CpuStages::new(Some(t)).unwrap();
        bench_impl(c, &format!("cpu-{t}t"), &mut cpu);
    }
    match GpuStages::new(GpuOptions::default()) {
        Ok(mut g) => bench_impl(c, "gpu", &mut g),
        Err(e) => eprintln!("no GPU benchmark: {e:#}"),
    }
}

criterion_group!(benches, stages);
criterion_main!(benches);
