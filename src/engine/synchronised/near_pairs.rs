//! The near-list regime's cell list: cubic cells of side `>= sigma + D`, filled by a counting
//! sort, and the pairs within `sigma + D` found over each particle's own cell and its 13
//! forward neighbours (half shell: every unordered pair of neighbouring cells once; with at
//! least 3 cells per side these are distinct cells and no pair of cells is visited twice).

use crate::geometry::{PeriodicBox, Vec3, norm2, sub};
use crate::state::State;

use super::{cell_coord, cells_per_side};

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
    ///
    /// The 13 forward cells of cell (x, y, z) are the cell after it in its row and the cells
    /// x - 1, x, x + 1 of the 4 forward rows (y + 1, z), (y - 1..=y + 1, z + 1): cells of a row
    /// are contiguous in the sorted order, so each row's three cells are one range of slots
    /// (two where the row wraps).
    pub fn list_pairs(&self, bbox: &PeriodicBox, pos: &[Vec3], skin: f64, out: &mut Vec<[u32; 2]>) {
        out.clear();
        let dims = self.dims;
        let cut2 = (1.0 + skin) * (1.0 + skin);
        let start = &self.start;
        let slot = |k: u32| -> u32 {
            if self.sorted {
                k
            } else {
                self.order[k as usize]
            }
        };
        let prev = |c: usize| if c == 0 { dims - 1 } else { c - 1 };
        let next = |c: usize| if c + 1 == dims { 0 } else { c + 1 };
        // The slots of cells x - 1, x, x + 1 of row `row`: one range, or two where it wraps.
        let three = |row: usize, x: usize| -> [(u32, u32); 2] {
            let base = row * dims;
            let (lo, hi) = (x as isize - 1, x + 1);
            if lo >= 0 && hi < dims {
                [(start[base + lo as usize], start[base + hi + 1]), (0, 0)]
            } else if lo < 0 {
                // Cells dims - 1 and 0, 1.
                [
                    (start[base], start[base + hi + 1]),
                    (start[base + dims - 1], start[base + dims]),
                ]
            } else {
                // Cells x - 1, x = dims - 1 and 0.
                [
                    (start[base + lo as usize], start[base + dims]),
                    (start[base], start[base + 1]),
                ]
            }
        };
        for z in 0..dims {
            let z1 = next(z);
            for y in 0..dims {
                let row = z * dims + y;
                let rows = [
                    z * dims + next(y),
                    z1 * dims + prev(y),
                    z1 * dims + y,
                    z1 * dims + next(y),
                ];
                for x in 0..dims {
                    let c = row * dims + x;
                    let (lo, hi) = (start[c], start[c + 1]);
                    if lo == hi {
                        continue;
                    }
                    let mut ranges = [(0u32, 0u32); 9];
                    let after = row * dims + next(x);
                    ranges[0] = (start[after], start[after + 1]);
                    for (k, &r) in rows.iter().enumerate() {
                        let [p, q] = three(r, x);
                        ranges[1 + 2 * k] = p;
                        ranges[2 + 2 * k] = q;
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
                        for &(a, b) in &ranges {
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
