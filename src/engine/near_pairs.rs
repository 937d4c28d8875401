//! The near-list regime's cell list: cubic cells of side `>= sigma + D`, filled by a counting
//! sort, and the pairs within `sigma + D` found over each particle's own cell and its 13
//! forward neighbours (half shell: every unordered pair of neighbouring cells once).

use crate::geometry::{PeriodicBox, Vec3, norm2, sub};
use crate::state::State;

use super::{cell_coord, cells_per_side};

/// Offsets (dx, dy, dz) of the 13 forward neighbour cells: those after (0, 0, 0) in (z, y, x)
/// order. With at least 3 cells per side, c + o and c are distinct and no other o' in the set
/// gives the same unordered pair of cells.
const FORWARD: [(isize, isize, isize); 13] = {
    let mut out = [(0, 0, 0); 13];
    let mut k = 0;
    let mut z = -1;
    while z <= 1 {
        let mut y = -1;
        while y <= 1 {
            let mut x = -1;
            while x <= 1 {
                if z > 0 || (z == 0 && (y > 0 || (y == 0 && x > 0))) {
                    out[k] = (x, y, z);
                    k += 1;
                }
                x += 1;
            }
            y += 1;
        }
        z += 1;
    }
    out
};

/// Slots binned into cells: `order[start[c]..start[c + 1]]` are the slots of cell c, or, where
/// the state itself was sorted, the slots `start[c]..start[c + 1]`.
#[derive(Debug, Default)]
pub struct CellList {
    dims: usize,
    start: Vec<u32>,
    order: Vec<u32>,
    /// The slots are in cell order (`order` unused).
    sorted: bool,
    cell: Vec<u32>,
    scratch_pos: Vec<Vec3>,
    scratch_vel: Vec<Vec3>,
    scratch_id: Vec<u32>,
}

impl CellList {
    /// Bin `pos` (wrapped) into cells for skin D: `cell`, `start` and `order` filled.
    pub fn bin(&mut self, bbox: &PeriodicBox, pos: &[Vec3], skin: f64) {
        let dims = cells_per_side(bbox, skin);
        assert!(dims > 0, "box too small for a near list with skin {skin}");
        self.dims = dims;
        let scale = dims as f64 * bbox.inv_length;
        self.cell.clear();
        self.cell.extend(pos.iter().map(|p| {
            let [x, y, z] = p.map(|c| cell_coord(c, scale, dims));
            ((z * dims + y) * dims + x) as u32
        }));
        let cells = dims * dims * dims;
        self.start.clear();
        self.start.resize(cells + 1, 0);
        for &c in &self.cell {
            self.start[c as usize + 1] += 1;
        }
        for k in 1..=cells {
            self.start[k] += self.start[k - 1];
        }
        self.order.clear();
        self.order.resize(pos.len(), 0);
        let mut next = self.start[..cells].to_vec();
        for (s, &c) in self.cell.iter().enumerate() {
            let k = &mut next[c as usize];
            self.order[*k as usize] = s as u32;
            *k += 1;
        }
        self.sorted = false;
    }

    /// Bin the state's positions and reorder its slots (positions, velocities, ids) by cell.
    pub fn sort_state(&mut self, state: &mut State, skin: f64) {
        self.bin(&state.bbox, &state.pos, skin);
        permute(&mut state.pos, &self.order, &mut self.scratch_pos);
        permute(&mut state.vel, &self.order, &mut self.scratch_vel);
        permute(&mut state.id, &self.order, &mut self.scratch_id);
        self.sorted = true;
    }

    /// Every pair of slots within `sigma + skin` of each other at `pos` (minimum image), into
    /// `out` (cleared first), in the order of the cells.
    pub fn list_pairs(&self, bbox: &PeriodicBox, pos: &[Vec3], skin: f64, out: &mut Vec<[u32; 2]>) {
        out.clear();
        let dims = self.dims as isize;
        let cut2 = (1.0 + skin) * (1.0 + skin);
        let slot = |k: u32| -> u32 { if self.sorted { k } else { self.order[k as usize] } };
        let wrap = |c: isize| -> usize { c.rem_euclid(dims) as usize };
        for z in 0..dims {
            for y in 0..dims {
                for x in 0..dims {
                    let c = ((z * dims + y) * dims + x) as usize;
                    let (lo, hi) = (self.start[c], self.start[c + 1]);
                    if lo == hi {
                        continue;
                    }
                    let mut forward = [(0u32, 0u32); 13];
                    for (f, &(dx, dy, dz)) in forward.iter_mut().zip(&FORWARD) {
                        let d = (wrap(z + dz) * self.dims + wrap(y + dy)) * self.dims + wrap(x + dx);
                        *f = (self.start[d], self.start[d + 1]);
                    }
                    for k in lo..hi {
                        let i = slot(k);
                        let pi = pos[i as usize];
                        let mut test = |j: u32| {
                            if norm2(bbox.min_image(sub(pi, pos[j as usize]))) < cut2 {
                                out.push([i, j]);
                            }
                        };
                        for k2 in k + 1..hi {
                            test(slot(k2));
                        }
                        for &(a, b) in &forward {
                            for k2 in a..b {
                                test(slot(k2));
                            }
                        }
                    }
                }
            }
        }
    }
}

/// `v[k] = old v[order[k]]` for every k.
fn permute<T: Copy>(v: &mut Vec<T>, order: &[u32], scratch: &mut Vec<T>) {
    scratch.clear();
    scratch.extend(order.iter().map(|&s| v[s as usize]));
    std::mem::swap(v, scratch);
}
