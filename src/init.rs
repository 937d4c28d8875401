//! Initial states: random non-overlapping positions (or an FCC lattice) and random velocities
//! with zero total momentum, all drawn from Philox streams of the seed, so a seed is a state.

use rand::Rng;

use crate::geometry::{PeriodicBox, Vec3, norm2, sub};
use crate::philox::{PhiloxRng, Stream};
use crate::state::State;

/// How initial velocity components are drawn (then shifted to zero mean).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum VelocityLaw {
    /// Components uniform in `[-half_width, half_width]`: T(0) = half_width^2 / 3 before the
    /// mean is removed. The study gives no law; physics.md fixes half_width = 1, T(0) = 1/3.
    Uniform { half_width: f64 },
    /// Components Gaussian with variance `temperature` (a Maxwellian of that T).
    Gaussian { temperature: f64 },
}

/// How initial positions are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Placement {
    /// Random sequential addition without overlap, cell-accelerated. Works up to a packing
    /// fraction of ~0.3 at a reasonable cost (the jamming limit of random addition is ~0.38).
    Random,
    /// The first N sites of the smallest face-centred cubic lattice that holds N, which reaches
    /// any packing fraction below 0.7405 (close packing).
    Lattice,
}

/// Everything that defines an initial state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InitConfig {
    /// Number of particles N.
    pub n: usize,
    /// Number density n (particles per unit volume, sigma = 1).
    pub density: f64,
    pub velocities: VelocityLaw,
    pub placement: Placement,
    /// Seed of the Philox streams.
    pub seed: u64,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum InitError {
    #[error("system.n = {0} is out of range: need at least 1 particle")]
    NoParticles(usize),
    #[error(
        "system.density = {density} is impossible for hard spheres: packing fraction {phi:.4} exceeds close packing 0.7405; lower system.density"
    )]
    AboveClosePacking { density: f64, phi: f64 },
    #[error(
        "system.density = {density} (packing fraction {phi:.4}) is too dense for random placement: particle {placed} found no free spot in {tries} tries; set system.placement = \"lattice\" or lower system.density"
    )]
    RandomPlacementFailed {
        density: f64,
        phi: f64,
        placed: usize,
        tries: usize,
    },
    #[error(
        "system.n = {n} at system.density = {density} gives a box of side {length:.3}, too small for spheres of diameter 1 in a periodic box (need L > 2)"
    )]
    BoxTooSmall { n: usize, density: f64, length: f64 },
}

/// Packing fraction phi = pi n / 6 of number density n (sigma = 1).
pub fn packing_fraction(density: f64) -> f64 {
    std::f64::consts::PI * density / 6.0
}

const CLOSE_PACKING: f64 = 0.740_480_489_693_061;
const MAX_TRIES: usize = 2000;

/// Build the initial state of `cfg`.
pub fn initial_state(cfg: &InitConfig) -> Result<State, InitError> {
    if cfg.n == 0 {
        return Err(InitError::NoParticles(cfg.n));
    }
    let phi = packing_fraction(cfg.density);
    if phi >= CLOSE_PACKING {
        return Err(InitError::AboveClosePacking {
            density: cfg.density,
            phi,
        });
    }
    let bbox = PeriodicBox::for_density(cfg.n, cfg.density);
    if bbox.length <= 2.0 {
        return Err(InitError::BoxTooSmall {
            n: cfg.n,
            density: cfg.density,
            length: bbox.length,
        });
    }
    let pos = match cfg.placement {
        Placement::Random => random_positions(cfg, &bbox, phi)?,
        Placement::Lattice => lattice_positions(cfg, &bbox, phi)?,
    };
    let mut state = State::new(bbox, pos, random_velocities(cfg));
    state.remove_mean_velocity();
    Ok(state)
}

fn random_velocities(cfg: &InitConfig) -> Vec<Vec3> {
    let mut rng = PhiloxRng::new(cfg.seed, Stream::Velocities);
    (0..cfg.n)
        .map(|_| match cfg.velocities {
            VelocityLaw::Uniform { half_width } => {
                let mut u = || half_width * (2.0 * rng.random::<f64>() - 1.0);
                [u(), u(), u()]
            }
            VelocityLaw::Gaussian { temperature } => {
                let s = temperature.sqrt();
                let mut g = || s * gaussian(&mut rng);
                [g(), g(), g()]
            }
        })
        .collect()
}

/// A standard normal by Box-Muller (one of the pair, for simplicity).
fn gaussian(rng: &mut PhiloxRng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Random sequential addition with a grid of cells of side >= 1 holding linked lists.
fn random_positions(
    cfg: &InitConfig,
    bbox: &PeriodicBox,
    phi: f64,
) -> Result<Vec<Vec3>, InitError> {
    let mut rng = PhiloxRng::new(cfg.seed, Stream::Positions);
    // With fewer than 3 cells a side the 27 neighbours alias; one cell holding all is exact.
    let dims = match bbox.length.floor() as usize {
        d if d >= 3 => d,
        _ => 1,
    };
    let width = bbox.length / dims as f64;
    let mut head = vec![u32::MAX; dims * dims * dims];
    let mut next: Vec<u32> = Vec::with_capacity(cfg.n);
    let mut pos: Vec<Vec3> = Vec::with_capacity(cfg.n);
    let cell = |x: f64| ((x / width) as usize).min(dims - 1);
    let wrap = |c: usize, d: usize| (c + dims + d - 1) % dims;
    let span = if dims == 1 { 1..2 } else { 0..3 };
    for placed in 0..cfg.n {
        let mut found = None;
        'tries: for _ in 0..MAX_TRIES {
            let r = bbox.wrap(std::array::from_fn(|_| bbox.length * rng.random::<f64>()));
            let (cx, cy, cz) = (cell(r[0]), cell(r[1]), cell(r[2]));
            for dz in span.clone() {
                for dy in span.clone() {
                    for dx in span.clone() {
                        let c = (wrap(cz, dz) * dims + wrap(cy, dy)) * dims + wrap(cx, dx);
                        let mut k = head[c];
                        while k != u32::MAX {
                            if norm2(bbox.min_image(sub(r, pos[k as usize]))) < 1.0 {
                                continue 'tries;
                            }
                            k = next[k as usize];
                        }
                    }
                }
            }
            found = Some((r, (cz * dims + cy) * dims + cx));
            break;
        }
        let Some((r, c)) = found else {
            return Err(InitError::RandomPlacementFailed {
                density: cfg.density,
                phi,
                placed,
                tries: MAX_TRIES,
            });
        };
        pos.push(r);
        next.push(head[c]);
        head[c] = placed as u32;
    }
    Ok(pos)
}

/// First N sites of an M^3 FCC lattice (4 sites per unit cell) filling the box.
fn lattice_positions(
    cfg: &InitConfig,
    bbox: &PeriodicBox,
    phi: f64,
) -> Result<Vec<Vec3>, InitError> {
    let m = ((cfg.n as f64 / 4.0).cbrt().ceil() as usize).max(1);
    let a = bbox.length / m as f64;
    if a / std::f64::consts::SQRT_2 < 1.0 {
        // Unreachable below close packing except by rounding of M; report as too dense.
        return Err(InitError::AboveClosePacking {
            density: cfg.density,
            phi,
        });
    }
    let basis = [
        [0.0, 0.0, 0.0],
        [0.5, 0.5, 0.0],
        [0.5, 0.0, 0.5],
        [0.0, 0.5, 0.5],
    ];
    let mut pos = Vec::with_capacity(cfg.n);
    'fill: for z in 0..m {
        for y in 0..m {
            for x in 0..m {
                for b in basis {
                    if pos.len() == cfg.n {
                        break 'fill;
                    }
                    // Offset by a quarter cell so no site sits exactly on a box face.
                    let r = [
                        (x as f64 + b[0] + 0.25) * a,
                        (y as f64 + b[1] + 0.25) * a,
                        (z as f64 + b[2] + 0.25) * a,
                    ];
                    pos.push(bbox.wrap(r));
                }
            }
        }
    }
    Ok(pos)
}
