//! Plain particle data: what a run *is* at a step boundary, nothing about how it is advanced.

use crate::geometry::{PeriodicBox, Vec3, norm2, sub, truncate_to_index};

/// The state of N identical hard spheres (m = 1, sigma = 1) in a periodic cube, synchronised:
/// every position is the position at `time`.
///
/// The arrays are parallel and indexed by *slot*. The engine reorders slots by cell at every
/// rebuild for memory locality, so a particle's permanent label is `id[slot]`, which also keys
/// its noise (see [`crate::philox`]). Observables are sums over slots and do not care.
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    /// The periodic box (side L in diameters).
    pub bbox: PeriodicBox,
    /// Positions, wrapped into `[0, L)^3`.
    pub pos: Vec<Vec3>,
    /// Velocities.
    pub vel: Vec<Vec3>,
    /// Permanent particle labels, `0..N` in some order.
    pub id: Vec<u32>,
    /// Simulated time t.
    pub time: f64,
    /// Collisions processed since the counters were last reset (tau = 2 collisions / N).
    pub collisions: u64,
    /// Kinetic energy dissipated by collisions since the counters were last reset (m = 1).
    pub energy_dissipated: f64,
}

impl State {
    /// N particles at `pos` with velocities `vel` (equal lengths), ids `0..N` in slot order, at
    /// time 0 with the counters at 0.
    pub fn new(bbox: PeriodicBox, pos: Vec<Vec3>, vel: Vec<Vec3>) -> Self {
        assert_eq!(pos.len(), vel.len(), "one velocity per position");
        let n = pos.len() as u32;
        Self {
            bbox,
            pos,
            vel,
            id: (0..n).collect(),
            time: 0.0,
            collisions: 0,
            energy_dissipated: 0.0,
        }
    }

    /// Number of particles N.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Number density n = N / L^3.
    pub fn density(&self) -> f64 {
        self.len() as f64 / self.bbox.volume()
    }

    /// tau: mean number of collisions per particle, `2 * collisions / N`.
    pub fn tau(&self) -> f64 {
        2.0 * self.collisions as f64 / self.len() as f64
    }

    /// Total kinetic energy `sum v^2 / 2` (m = 1), summed in slot order.
    pub fn kinetic_energy(&self) -> f64 {
        0.5 * self
            .vel
            .iter()
            .map(|v| v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            .sum::<f64>()
    }

    /// Granular temperature T = <v^2> / 3 (d = 3, m = 1).
    pub fn temperature(&self) -> f64 {
        2.0 * self.kinetic_energy() / (3.0 * self.len() as f64)
    }

    /// Total momentum `sum v`.
    pub fn momentum(&self) -> Vec3 {
        let mut p = [0.0; 3];
        for v in &self.vel {
            for k in 0..3 {
                p[k] += v[k];
            }
        }
        p
    }

    /// Subtract the mean velocity from every particle (the centre-of-mass reset).
    pub fn remove_mean_velocity(&mut self) {
        let p = self.momentum();
        let inv_n = 1.0 / self.len() as f64;
        let mean = [p[0] * inv_n, p[1] * inv_n, p[2] * inv_n];
        for v in &mut self.vel {
            for k in 0..3 {
                v[k] -= mean[k];
            }
        }
    }

    /// Multiply every velocity by `s` (free-cooling rescale; time runs 1/s faster after it).
    pub fn scale_velocities(&mut self, s: f64) {
        for v in &mut self.vel {
            for c in v.iter_mut() {
                *c *= s;
            }
        }
    }

    /// Smallest pair distance in units of sigma, by cells (tests and diagnostics; O(N)): exact
    /// wherever it is below 2, since every pair closer than a cell's side (at least 2) lies in
    /// neighbouring cells; a larger value says only that no two particles are closer than 2.
    pub fn min_pair_distance(&self) -> f64 {
        let n = self.len();
        let pair = |i: usize, j: usize| norm2(self.bbox.min_image(sub(self.pos[i], self.pos[j])));
        let mut best = f64::INFINITY;
        // Cells of side >= 2, at most ~8 N of them; below 3 a side, all pairs.
        let cap = (2.0 * (n as f64).cbrt()).ceil() as usize;
        let dims = ((self.bbox.length / 2.0).floor() as usize).min(cap.max(3));
        if dims < 3 {
            for i in 0..n {
                for j in 0..i {
                    best = best.min(pair(i, j));
                }
            }
            return best.sqrt();
        }
        let scale = dims as f64 * self.bbox.inv_length;
        let cell = |x: f64| truncate_to_index(self.bbox.wrap_coord(x) * scale, dims - 1);
        let index = |c: [usize; 3]| (c[2] * dims + c[1]) * dims + c[0];
        let of: Vec<[usize; 3]> = self.pos.iter().map(|r| r.map(cell)).collect();
        // The particles sorted by cell: those of cell k are `sorted[start[k]..start[k + 1]]`.
        let mut start = vec![0usize; dims.pow(3) + 1];
        for c in &of {
            start[index(*c) + 1] += 1;
        }
        for k in 1..start.len() {
            start[k] += start[k - 1];
        }
        let mut fill = start.clone();
        let mut sorted = vec![0usize; n];
        for (i, c) in of.iter().enumerate() {
            let k = index(*c);
            sorted[fill[k]] = i;
            fill[k] += 1;
        }
        let near = [dims - 1, 0, 1];
        for (i, c) in of.iter().enumerate() {
            for dz in near {
                for dy in near {
                    for dx in near {
                        let k = index([(c[0] + dx) % dims, (c[1] + dy) % dims, (c[2] + dz) % dims]);
                        for &j in &sorted[start[k]..start[k + 1]] {
                            if j != i {
                                best = best.min(pair(i, j));
                            }
                        }
                    }
                }
            }
        }
        best.sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::philox::{PhiloxRng, Stream};
    use rand::Rng;

    /// The cells' smallest distance is the all-pairs one wherever that is below 2, in boxes
    /// with and without cells.
    #[test]
    fn min_pair_distance_is_the_all_pairs_minimum() {
        for (n, length) in [(2000, 20.0), (300, 7.0), (50, 5.0), (2, 9.0)] {
            let mut rng = PhiloxRng::new(11, Stream::Test);
            let pos: Vec<Vec3> = (0..n)
                .map(|_| [0; 3].map(|_| rng.random::<f64>() * length))
                .collect();
            let s = State::new(PeriodicBox::new(length), pos, vec![[0.0; 3]; n]);
            let mut best = f64::INFINITY;
            for i in 0..n {
                for j in 0..i {
                    best = best.min(norm2(s.bbox.min_image(sub(s.pos[i], s.pos[j]))));
                }
            }
            let (cells, all) = (s.min_pair_distance(), best.sqrt());
            if all < 2.0 {
                assert_eq!(cells, all, "N = {n}, L = {length}");
            } else {
                assert!(cells >= 2.0, "N = {n}, L = {length}: {cells} against {all}");
            }
        }
    }
}
