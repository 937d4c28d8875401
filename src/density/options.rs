//! The options of `granular bench density`, their checks, and the plan of points they give.

use std::f64::consts::PI;

use anyhow::{Result, bail};

use crate::formats::density::DensityRow;
use crate::scene::{Method, Scene, ThermostatKind, VelocityKind};
use crate::theory;

/// The series. Every field has the CLI flag of the same name (`--mean-free-paths` for
/// `mean_free_paths`); [`DensityOptions::default`] gives the CLI's defaults, each chosen below.
#[derive(Clone, Debug, PartialEq)]
pub struct DensityOptions {
    /// Values of e: the study's extremes, 0.8 and 0.95.
    pub restitution: Vec<f64>,
    /// MD densities n (sigma^-3): 0.005 to 0.2, a factor ~2 apart, around the study's 0.02.
    pub densities: Vec<f64>,
    /// Box side in Enskog mean free paths that N is chosen for, L >= this x lambda: 10, so that
    /// the box holds many mean free paths at every n.
    pub mean_free_paths: f64,
    /// Smallest N: 10000 (the finite-sample bias of a2 from the sample T is about -0.67 / N,
    /// 7e-5 at 1e4, below the errors of a point).
    pub min_n: usize,
    /// Largest N: 100000, so that the dilute points stay affordable (at n = 0.005 ten mean free
    /// paths need 4.5e5; a capped point says so and the CSV records its L / lambda).
    pub max_n: usize,
    /// (density, N) pairs that replace the chosen N at that density, one point each: by default
    /// n = 0.1 at N = 1e4 and 4e4, the N check.
    pub n_at: Vec<(f64, usize)>,
    /// Samples N x window x seeds per MD point: 1.5e7, an a2 error of about 2e-4 per point.
    pub samples: f64,
    /// Seeds per point: 5, the fewest from which the error is the spread over seeds
    /// (independent, so right whatever the correlation time; `run::merge::FEW_SEEDS`).
    pub seeds: u64,
    /// Kicks per mean free time K of the MD: 40. With the matched Gaussian law the bias is below
    /// the study's own error up to K ~ 11 (docs/accuracy.md), so negligible at 40.
    pub kicks_per_free_time: f64,
    /// Settle window in temperature relaxation times 2 / (1 - e^2) (collisions per particle):
    /// 2, so that the gap between the start (the Enskog T_ss) and MD's T_ss, up to ~2% at
    /// n = 0.2, has decayed to e^-2 of itself before the window and averages below 1e-4 in it.
    pub settle_relaxation_times: f64,
    /// Smallest settle window, collisions per particle: 10 (a2 relaxes within ~3).
    pub settle_min: f64,
    /// Run the DSMC point of each e: true.
    pub dsmc: bool,
    /// Density of the DSMC point: the study's 0.02 (its a_k do not depend on n).
    pub dsmc_density: f64,
    /// N of the DSMC point: 100000 (no box, so only the finite-sample bias, 7e-6, matters).
    pub dsmc_n: usize,
    /// Samples N x window x seeds of the DSMC point: 3e7, twice the MD's, so that the MD
    /// extrapolation's error dominates the comparison.
    pub dsmc_samples: f64,
    /// Kicks per mean free time of the DSMC; 0 (the default): the continuum thermostat
    /// (`thermostat.dt = 0`), the kicks' exact dt -> 0 limit.
    pub dsmc_kicks_per_free_time: f64,
}

impl Default for DensityOptions {
    fn default() -> Self {
        DensityOptions {
            restitution: vec![0.8, 0.95],
            densities: vec![0.005, 0.01, 0.02, 0.05, 0.1, 0.2],
            mean_free_paths: 10.0,
            min_n: 10_000,
            max_n: 100_000,
            n_at: vec![(0.1, 10_000), (0.1, 40_000)],
            samples: 1.5e7,
            seeds: 5,
            kicks_per_free_time: 40.0,
            settle_relaxation_times: 2.0,
            settle_min: 10.0,
            dsmc: true,
            dsmc_density: 0.02,
            dsmc_n: 100_000,
            dsmc_samples: 3e7,
            dsmc_kicks_per_free_time: 0.0,
        }
    }
}

/// The Enskog mean free path at density n, lambda = 1 / (sqrt 2 pi n chi(n)) (diameters).
pub fn mean_free_path(density: f64) -> f64 {
    1.0 / (2f64.sqrt() * PI * density * theory::chi_carnahan_starling(density))
}

/// The smallest N whose box at density n holds `m` mean free paths, n (m lambda)^3, rounded up
/// to a multiple of 1000.
pub fn n_for_mean_free_paths(density: f64, m: f64) -> usize {
    let n = density * (m * mean_free_path(density)).powi(3);
    ((n / 1000.0).ceil() as usize * 1000).max(1000)
}

/// The largest density the random placement reaches comfortably (packing fraction ~0.26).
const MAX_DENSITY: f64 = 0.5;

impl DensityOptions {
    /// Check every option; an error names the flag, the value and the fix.
    pub fn validate(&self) -> Result<()> {
        if self.restitution.is_empty() {
            bail!("--e: no value given; give e.g. --e 0.8,0.95");
        }
        for &e in &self.restitution {
            if !(e > 0.0 && e < 1.0) {
                bail!(
                    "--e {e}: the white-noise steady state needs 0 < e < 1 (e = 1 heats without \
                     bound); give e.g. --e 0.8,0.95"
                );
            }
        }
        if self.densities.is_empty() {
            bail!("--density: no value given; give e.g. --density 0.005,0.01,0.02,0.05");
        }
        for &n in self.densities.iter().chain([&self.dsmc_density]) {
            if !(n > 0.0 && n <= MAX_DENSITY) {
                let flag = if self.densities.contains(&n) {
                    "--density"
                } else {
                    "--dsmc-density"
                };
                bail!(
                    "{flag} {n}: a density must lie in (0, {MAX_DENSITY}] (the random placement's \
                     reach); give e.g. {flag} 0.02"
                );
            }
        }
        for &(n, count) in &self.n_at {
            if !self.densities.iter().any(|d| (d - n).abs() < 1e-12) {
                bail!(
                    "--n-at {n}={count}: {n} is not one of the --density values {:?}; add it to \
                     --density or give one of them",
                    self.densities
                );
            }
            if count < 2 {
                bail!("--n-at {n}={count}: N must be at least 2; give e.g. --n-at {n}=10000");
            }
        }
        if !(self.mean_free_paths >= 0.0 && self.mean_free_paths.is_finite()) {
            bail!(
                "--mean-free-paths {}: must be a finite number >= 0; give e.g. --mean-free-paths 10",
                self.mean_free_paths
            );
        }
        if self.min_n < 2 || self.min_n > self.max_n {
            bail!(
                "--min-n {} --max-n {}: need 2 <= min-n <= max-n; give e.g. --min-n 10000 --max-n \
                 100000",
                self.min_n,
                self.max_n
            );
        }
        for (flag, v) in [
            ("--samples", self.samples),
            ("--dsmc-samples", self.dsmc_samples),
            ("--kpft", self.kicks_per_free_time),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                bail!("{flag} {v}: must be a positive number; give e.g. {flag} 40");
            }
        }
        if self.seeds < 2 {
            bail!(
                "--seeds {}: errors need at least 2 seeds (5 or more: the spread over seeds); \
                 give e.g. --seeds 5",
                self.seeds
            );
        }
        if !(self.dsmc_kicks_per_free_time >= 0.0 && self.dsmc_kicks_per_free_time.is_finite()) {
            bail!(
                "--dsmc-kpft {}: must be >= 0 (0: the continuum thermostat); give e.g. --dsmc-kpft 0",
                self.dsmc_kicks_per_free_time
            );
        }
        if !(self.settle_relaxation_times >= 0.0 && self.settle_min >= 0.0) {
            bail!(
                "--settle {} --settle-min {}: must be >= 0; give e.g. --settle 2 --settle-min 10",
                self.settle_relaxation_times,
                self.settle_min
            );
        }
        if self.dsmc_n < 2 {
            bail!(
                "--dsmc-n {}: N must be at least 2; give e.g. --dsmc-n 100000",
                self.dsmc_n
            );
        }
        Ok(())
    }

    /// The MD N at density n: the `n_at` values given for it, else the N that holds
    /// `mean_free_paths` mean free paths, within [min_n, max_n].
    pub fn ns_at(&self, density: f64) -> Vec<usize> {
        let given: Vec<usize> = self
            .n_at
            .iter()
            .filter(|(d, _)| (d - density).abs() < 1e-12)
            .map(|&(_, n)| n)
            .collect();
        if !given.is_empty() {
            return given;
        }
        let n = n_for_mean_free_paths(density, self.mean_free_paths);
        vec![n.clamp(self.min_n, self.max_n)]
    }

    /// Every point, per e: the MD densities in increasing order (each of its N), then the DSMC.
    pub fn plan(&self, base: &Scene) -> Vec<DensityPoint> {
        let mut densities = self.densities.clone();
        densities.sort_by(f64::total_cmp);
        let mut out = Vec::new();
        for &e in &self.restitution {
            let settle = self
                .settle_min
                .max(self.settle_relaxation_times * 2.0 / (1.0 - e * e));
            for &d in &densities {
                for n in self.ns_at(d) {
                    let window = self.samples / (n as f64 * self.seeds as f64);
                    let k = self.kicks_per_free_time;
                    out.push(DensityPoint::new(
                        base,
                        Method::Md,
                        e,
                        d,
                        n,
                        k,
                        settle,
                        window,
                    ));
                }
            }
            if self.dsmc {
                let n = self.dsmc_n;
                let window = self.dsmc_samples / (n as f64 * self.seeds as f64);
                let k = self.dsmc_kicks_per_free_time;
                let (d, s) = (self.dsmc_density, settle);
                out.push(DensityPoint::new(base, Method::Dsmc, e, d, n, k, s, window));
            }
        }
        for p in &mut out {
            p.seeds = self.seeds;
        }
        out
    }
}

/// One point of the series, as planned.
#[derive(Clone, Debug, PartialEq)]
pub struct DensityPoint {
    /// MD or DSMC.
    pub method: Method,
    /// Coefficient of restitution.
    pub e: f64,
    /// Number density n (sigma^-3).
    pub density: f64,
    /// Particles N.
    pub n: usize,
    /// Independent seeds.
    pub seeds: u64,
    /// Collisions per particle discarded before the window (per seed).
    pub settle: f64,
    /// Collisions per particle averaged over (per seed).
    pub window: f64,
    /// Kicks per mean free time K (0: the continuum thermostat).
    pub kicks_per_free_time: f64,
    /// Kick interval dt = 1 / (K omega(T_enskog)), time units (0: the continuum thermostat).
    pub dt: f64,
    /// The Enskog energy balance's T_ss at (n, N) with the hierarchy's a2, a3: the start.
    pub t_enskog: f64,
    /// L / lambda of the box.
    pub mean_free_paths: f64,
}

impl DensityPoint {
    #[allow(clippy::too_many_arguments)]
    fn new(
        base: &Scene,
        method: Method,
        e: f64,
        density: f64,
        n: usize,
        k: f64,
        settle: f64,
        window: f64,
    ) -> DensityPoint {
        let th = &base.thermostat;
        let [a2, a3, _, _] = theory::white_noise_sonine(e);
        let heating = theory::heating_rate(th.r, n, th.noise);
        let t_enskog = theory::steady_temperature(density, e, heating, a2, a3);
        let dt = if k > 0.0 {
            1.0 / (k * theory::collision_frequency(density, t_enskog, a2))
        } else {
            0.0
        };
        DensityPoint {
            method,
            e,
            density,
            n,
            seeds: 1,
            settle,
            window,
            kicks_per_free_time: k,
            dt,
            t_enskog,
            mean_free_paths: (n as f64 / density).cbrt() / mean_free_path(density),
        }
    }

    /// The scene of the point: `base` with the gas started as a Maxwellian at T_enskog, no
    /// relaxation, the window after the settle, one sample per collision per particle.
    pub fn scene(&self, base: &Scene) -> Result<Scene> {
        let mut scene = base.clone();
        scene.name = format!("density-{}", self.dir_name());
        scene.method = self.method;
        scene.system.n = self.n;
        scene.system.density = self.density;
        scene.seeds.count = self.seeds;
        scene.initial.velocities = VelocityKind::Gaussian;
        scene.initial.scale = self.t_enskog;
        scene.relaxation.tau = 0.0;
        scene.run.restitution = vec![self.e];
        scene.run.tau = self.settle + self.window;
        scene.thermostat.kind = ThermostatKind::WhiteNoise;
        scene.thermostat.dt = self.dt;
        scene.sampling.steady_from_tau = self.settle;
        scene.sampling.interval_tau = 1.0;
        scene.sampling.vdf_at_tau = Vec::new();
        scene.sampling.snapshot_at_tau = Vec::new();
        scene.sampling.snapshot_at_end = false;
        scene.validate()?;
        Ok(scene)
    }

    /// The point's name, `md_e0.800_n0.0200_N10000` (its scene is `density-<name>`).
    pub fn dir_name(&self) -> String {
        format!(
            "{}_e{:.3}_n{:.4}_N{}",
            self.method.name(),
            self.e,
            self.density,
            self.n
        )
    }

    /// For progress lines: `md e = 0.8, n = 0.02, N = 10000 (L = 7.2 mean free paths)`.
    pub fn label(&self) -> String {
        format!(
            "{} e = {}, n = {}, N = {} (L = {:.1} mean free paths)",
            self.method.name(),
            self.e,
            self.density,
            self.n,
            self.mean_free_paths
        )
    }

    /// Whether `row` is this point's result (same method, e, n, N, noise law, K, seeds and
    /// first seed, settle, window and T_enskog, which carries r), so that a series can resume.
    pub fn matches(&self, row: &DensityRow, base: &Scene) -> bool {
        let same = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0);
        row.method == self.method.name()
            && row.n == self.n
            && row.seeds == self.seeds
            && row.first_seed.is_none_or(|f| f == base.seeds.first)
            && row.noise == base.thermostat.noise.name()
            && same(row.e, self.e)
            && same(row.density, self.density)
            && same(row.kicks_per_free_time, self.kicks_per_free_time)
            && same(row.settle, self.settle)
            && same(row.window, self.window)
            && same(row.t_enskog, self.t_enskog)
    }
}
