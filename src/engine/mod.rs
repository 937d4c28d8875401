//! The event-driven engine: advances a synchronised [`State`] exactly from t to t + h.
//!
//! Design (performance.md; DynamO's split of prediction and execution):
//! - A step `[t, t + h]` is cut into substeps short enough that a particle at `skin_speeds`
//!   times the rms speed moves at most the skin D (`max_skin`) in one.
//! - At each substep start the column grid is rebuilt (columns along x of side `>= sigma + 2 D`,
//!   sorted by x; see [`columns`]), the slots are reordered by column and x, and every particle's
//!   earliest event *before the substep's end* is found by one half-shell sweep. No
//!   cell-crossing events exist: the only bookkeeping event is the rare *escape* of a particle
//!   that reaches the edge of its skin (faster than assumed, or sped up by a collision), which
//!   re-anchors it into its new column.
//! - One pending event per particle in a binary heap with lazy invalidation by counters.
//! - Positions are streamed lazily; only collisions and the step end move them (escapes and
//!   substep boundaries do not), so the arithmetic is the same as the brute-force reference's.
//!
//! Between two calls of [`Engine::advance`] the caller may change every velocity (the kicks).

mod calendar;
pub mod columns;
mod events;
mod free_flight;
mod huge;
pub mod predict;
mod sweep;

pub use free_flight::{DEFAULT_CELL_WIDTH, FreeFlightEngine, FreeFlightStats, MIN_DIMS};

use std::collections::BinaryHeap;

use crate::collision::{collide, escape_time};
use crate::geometry::{Vec3, axpy, sub};
use crate::state::State;
use columns::{ColumnGrid, NONE};
use events::{ESCAPE, Event};
use predict::{pair_time, stream};

/// Parameters of the engine.
#[derive(Clone, Debug, PartialEq)]
pub struct EngineConfig {
    /// Normal coefficient of restitution e, in (0, 1]. Default 1 (elastic).
    pub restitution: f64,
    /// Skin D bound in diameters. Larger skins mean wider columns (more candidates per
    /// prediction) but longer substeps; 1.0 (columns of ~3 diameters) is where the elastic
    /// benchmark is fastest at n = 0.02.
    pub max_skin: f64,
    /// The speed, in units of the rms speed, that may cross the skin in one substep without an
    /// escape event. 2 leaves ~0.7% of a Maxwellian gas escaping per full-length substep.
    pub skin_speeds: f64,
    /// Smallest column side (diameters). Columns narrower than the skin needs cost more in
    /// bookkeeping than they save in pair tests; see `granular bench engine`.
    pub min_cell_width: f64,
    /// Inelastic-collapse guard: more than this many collisions per particle in one substep
    /// (where ~0.1 are expected) stops the run with [`EngineError::InelasticCollapse`].
    pub collapse_limit: f64,
    /// Threads for the prediction sweep of synchronised substeps (planes split among them;
    /// bit for bit the one-thread result). 1 = sequential. Default 1: a run fills the cores
    /// with tasks, which scales better.
    pub threads: usize,
    /// Record every collision (time, ids) for tests.
    pub record_collisions: bool,
}

impl Default for EngineConfig {
    fn default() -> Self {
        Self {
            restitution: 1.0,
            max_skin: 1.0,
            skin_speeds: 2.0,
            min_cell_width: 2.0,
            collapse_limit: 1000.0,
            threads: 1,
            record_collisions: false,
        }
    }
}

/// Why the engine stopped.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EngineError {
    #[error(
        "inelastic collapse at t = {time:.6e}: {collisions} collisions among {n} particles within one substep of length {substep:.3e} (more than {limit} per particle); raise the restitution coefficient, lower the density, or enable a collapse guard"
    )]
    InelasticCollapse {
        time: f64,
        collisions: u64,
        n: usize,
        substep: f64,
        limit: f64,
    },
    #[error("the box (L = {length}) is too small for hard spheres of diameter 1: it needs L > 2")]
    BoxTooSmall { length: f64 },
    #[error("a velocity is not finite (slot {slot}): the state is corrupt")]
    NonFiniteVelocity { slot: usize },
}

/// One collision, for tests: time and the two permanent ids (smaller first).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CollisionRecord {
    pub time: f64,
    pub ids: (u32, u32),
}

/// Counters of the work done, cumulative over the engine's life.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EngineStats {
    pub substeps: u64,
    pub collisions: u64,
    pub escapes: u64,
    /// Popped events whose partner had changed (re-predicted) or whose owner had (discarded).
    pub stale_events: u64,
    pub pair_tests: u64,
}

/// The engine: configuration and scratch space, no physical state of its own.
#[derive(Debug, Default)]
pub struct Engine {
    pub config: EngineConfig,
    pub stats: EngineStats,
    pub log: Vec<CollisionRecord>,
    grid: ColumnGrid,
    t_loc: Vec<f64>,
    anchor: Vec<Vec3>,
    counter: Vec<u32>,
    best_t: Vec<f64>,
    best_p: Vec<u32>,
    order: Vec<u32>,
    scratch_v: Vec<Vec3>,
    scratch_u: Vec<u32>,
    scratch_t: Vec<f64>,
    heap: BinaryHeap<Event>,
    skin: f64,
    /// Every slot's local time equals the substep start (the first substep of a step).
    synced: bool,
    pool: Option<rayon::ThreadPool>,
    /// One sweep scratch per thread.
    sweep_scratch: Vec<sweep::Scratch>,
}

/// What one substep sees: the end of its window and the live skin.
#[derive(Clone, Copy)]
struct Window {
    end: f64,
    skin: f64,
}

impl Engine {
    pub fn new(config: EngineConfig) -> Self {
        let pool = (config.threads > 1).then(|| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(config.threads)
                .build()
                .expect("rayon thread pool")
        });
        Self {
            config,
            pool,
            ..Default::default()
        }
    }

    /// Advance `state` exactly from `state.time` to `state.time + h`, processing every collision
    /// in time order; on return every particle is synchronised at the new time and wrapped.
    pub fn advance(&mut self, state: &mut State, h: f64) -> Result<(), EngineError> {
        assert!(
            h >= 0.0 && h.is_finite(),
            "step length must be finite and >= 0"
        );
        let n = state.len();
        if state.bbox.length <= 2.0 {
            return Err(EngineError::BoxTooSmall {
                length: state.bbox.length,
            });
        }
        let t_start = state.time;
        let t_final = t_start + h;
        self.t_loc.clear();
        self.t_loc.resize(n, t_start);
        let mut now = t_start;
        while now < t_final && n > 1 {
            let win = self.plan_substep(state, now, t_final)?;
            self.rebuild(state, now, win);
            self.sweep(state, now, win);
            if let Err(e) = self.run_events(state, now, win) {
                // Leave a consistent state behind: everyone at the moment of failure.
                if let EngineError::InelasticCollapse { time, .. } = e {
                    self.synchronise(state, time);
                }
                return Err(e);
            }
            self.stats.substeps += 1;
            now = win.end;
        }
        self.synchronise(state, t_final);
        Ok(())
    }

    /// Stream every particle to time `t`, wrap it into the box, and set the state's clock.
    fn synchronise(&mut self, state: &mut State, t: f64) {
        for (k, p) in state.pos.iter_mut().enumerate() {
            *p = state.bbox.wrap(axpy(*p, state.vel[k], t - self.t_loc[k]));
            self.t_loc[k] = t;
        }
        state.time = t;
    }

    /// Choose the substep's end and skin from the rms speed.
    fn plan_substep(
        &mut self,
        state: &State,
        now: f64,
        t_final: f64,
    ) -> Result<Window, EngineError> {
        let bbox = state.bbox;
        let sum_v2 = checked_sum_speed2(state)?;
        let v_rms = (sum_v2 / state.len() as f64).sqrt();
        let (dims_max, _) = ColumnGrid::layout(&bbox, self.config.max_skin);
        let skin_cap = if dims_max == 1 {
            self.config
                .max_skin
                .min(ColumnGrid::single_cell_max_skin(&bbox))
        } else {
            self.config.max_skin
        };
        let remaining = t_final - now;
        let speed = self.config.skin_speeds * v_rms;
        let mut h_sub = if speed > 0.0 {
            skin_cap / speed
        } else {
            remaining
        };
        // Split what is left evenly rather than leaving a sliver of a last substep.
        if h_sub < remaining {
            h_sub = remaining / (remaining / h_sub).ceil();
        }
        let end = if h_sub >= remaining {
            t_final
        } else {
            now + h_sub
        };
        let wanted = (speed * (end - now))
            .max(0.5 * (self.config.min_cell_width - 1.0))
            .min(skin_cap);
        let (dims, width) = ColumnGrid::layout(&bbox, wanted);
        // Use all the room the integer column count leaves, less a hair for round-off.
        let skin = if dims == 1 {
            ColumnGrid::single_cell_max_skin(&bbox)
        } else {
            0.5 * (width - 1.0) - 1e-9
        };
        self.grid.dims = dims;
        Ok(Window { end, skin })
    }

    /// Anchor every particle where it is now, bin, and reorder all slots by column and x.
    fn rebuild(&mut self, state: &mut State, now: f64, win: Window) {
        let n = state.len();
        self.skin = win.skin;
        let dims = self.grid.dims;
        self.synced = self.t_loc.iter().all(|&t| t == now);
        if self.synced {
            // Every particle is at its position now: the anchors are the positions, and the
            // local times need no permutation.
            self.grid
                .rebuild(&state.bbox, dims, &state.pos, &mut self.order);
            permute(&mut state.pos, &self.order, &mut self.scratch_v);
            self.anchor.clear();
            self.anchor.extend_from_slice(&state.pos);
        } else {
            self.anchor.clear();
            self.anchor
                .extend((0..n).map(|k| axpy(state.pos[k], state.vel[k], now - self.t_loc[k])));
            self.grid
                .rebuild(&state.bbox, dims, &self.anchor, &mut self.order);
            permute(&mut state.pos, &self.order, &mut self.scratch_v);
            permute(&mut self.anchor, &self.order, &mut self.scratch_v);
            permute(&mut self.t_loc, &self.order, &mut self.scratch_t);
        }
        permute(&mut state.vel, &self.order, &mut self.scratch_v);
        permute(&mut state.id, &self.order, &mut self.scratch_u);
        self.counter.clear();
        self.counter.resize(n, 0);
        self.heap.clear();
    }

    /// Earliest event of every slot before the window's end, then the heap.
    fn sweep(&mut self, state: &State, now: f64, win: Window) {
        let n = state.len();
        self.best_t.clear();
        self.best_p.clear();
        for v in &state.vel {
            let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            let te = now + win.skin / speed;
            if te < win.end {
                self.best_t.push(te);
                self.best_p.push(ESCAPE);
            } else {
                self.best_t.push(win.end);
                self.best_p.push(NONE);
            }
        }
        let threads = self.config.threads.max(1);
        self.sweep_scratch.resize_with(threads, Default::default);
        let best = (&mut self.best_t[..], &mut self.best_p[..]);
        match &self.pool {
            Some(pool) if self.synced => {
                self.stats.pair_tests += sweep::half_shell_parallel(
                    &self.grid,
                    state,
                    (now, win.end),
                    best,
                    &mut self.sweep_scratch,
                    pool,
                );
            }
            _ => {
                self.stats.pair_tests += sweep::half_shell(
                    &self.grid,
                    state,
                    (!self.synced).then_some(&self.t_loc[..]),
                    (now, win.end),
                    best,
                    &mut self.sweep_scratch[0],
                );
            }
        }
        let mut events = std::mem::take(&mut self.heap).into_vec();
        events.clear();
        for k in 0..n {
            if self.best_p[k] != NONE {
                events.push(Event {
                    time: self.best_t[k].max(now),
                    owner: k as u32,
                    partner: self.best_p[k],
                    owner_count: 0,
                    partner_count: 0,
                });
            }
        }
        self.heap = BinaryHeap::from(events);
    }

    /// Pop and execute events until the window's end.
    fn run_events(&mut self, state: &mut State, now: f64, win: Window) -> Result<(), EngineError> {
        let n = state.len();
        let e = self.config.restitution;
        let limit = (self.config.collapse_limit * n as f64) as u64;
        let mut collisions = 0u64;
        while let Some(ev) = self.heap.pop() {
            let i = ev.owner as usize;
            if self.counter[i] != ev.owner_count {
                self.stats.stale_events += 1;
                continue;
            }
            if ev.partner == ESCAPE {
                self.stats.escapes += 1;
                let a = axpy(state.pos[i], state.vel[i], ev.time - self.t_loc[i]);
                self.anchor[i] = a;
                let col = self.grid.column_of(&state.bbox, a);
                self.grid.arrive(i as u32, col);
                self.predict(state, i, ev.time, win);
                continue;
            }
            let j = ev.partner as usize;
            if self.counter[j] != ev.partner_count {
                self.stats.stale_events += 1;
                self.predict(state, i, ev.time, win);
                continue;
            }
            let t = ev.time;
            stream(&mut state.pos[i], state.vel[i], &mut self.t_loc[i], t);
            stream(&mut state.pos[j], state.vel[j], &mut self.t_loc[j], t);
            let dr = state.bbox.min_image(sub(state.pos[i], state.pos[j]));
            let (vi, vj) = pair_mut(&mut state.vel, i, j);
            state.energy_dissipated += collide(vi, vj, dr, e);
            state.collisions += 1;
            collisions += 1;
            self.stats.collisions += 1;
            self.counter[i] = self.counter[i].wrapping_add(1);
            self.counter[j] = self.counter[j].wrapping_add(1);
            if self.config.record_collisions {
                let (a, b) = (state.id[i], state.id[j]);
                self.log.push(CollisionRecord {
                    time: t,
                    ids: (a.min(b), a.max(b)),
                });
            }
            if collisions > limit {
                return Err(EngineError::InelasticCollapse {
                    time: t,
                    collisions,
                    n,
                    substep: win.end - now,
                    limit: self.config.collapse_limit,
                });
            }
            self.predict(state, i, t, win);
            self.predict(state, j, t, win);
        }
        Ok(())
    }

    /// Find slot i's earliest event from `now` and push it.
    fn predict(&mut self, state: &State, i: usize, now: f64, win: Window) {
        let (pos, vel, t_loc) = (&state.pos, &state.vel, &self.t_loc);
        let mut best_t = win.end;
        let mut best_p = NONE;
        let d = sub(axpy(pos[i], vel[i], now - t_loc[i]), self.anchor[i]);
        let te = now + escape_time(d, vel[i], self.skin);
        if te < best_t {
            best_t = te;
            best_p = ESCAPE;
        }
        let mut tests = 0u64;
        let (pi, vi, ti) = (pos[i], vel[i], t_loc[i]);
        let x = state.bbox.wrap_coord(self.anchor[i][0]);
        self.grid.for_each_candidate(self.grid.col_of[i], x, |k| {
            let k = k as usize;
            if k == i {
                return;
            }
            tests += 1;
            if let Some(tc) = pair_time(
                &state.bbox,
                pi,
                vi,
                ti,
                pos[k],
                vel[k],
                t_loc[k],
                now,
                best_t,
            ) {
                let tc = tc.max(now);
                if tc < best_t {
                    best_t = tc;
                    best_p = k as u32;
                }
            }
        });
        self.stats.pair_tests += tests;
        if best_p != NONE {
            let partner_count = if best_p == ESCAPE {
                0
            } else {
                self.counter[best_p as usize]
            };
            self.heap.push(Event {
                time: best_t,
                owner: i as u32,
                partner: best_p,
                owner_count: self.counter[i],
                partner_count,
            });
        }
    }
}

/// Sum of v^2 over all particles, refusing a non-finite velocity (both engines check at entry).
pub(crate) fn checked_sum_speed2(state: &State) -> Result<f64, EngineError> {
    let mut sum_v2 = 0.0;
    for (slot, v) in state.vel.iter().enumerate() {
        let v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        if !v2.is_finite() {
            return Err(EngineError::NonFiniteVelocity { slot });
        }
        sum_v2 += v2;
    }
    Ok(sum_v2)
}

/// Two distinct mutable elements of a slice (shared with the free-flight engine).
pub(crate) fn pair_mut<T>(v: &mut [T], i: usize, j: usize) -> (&mut T, &mut T) {
    assert_ne!(i, j);
    if i < j {
        let (a, b) = v.split_at_mut(j);
        (&mut a[i], &mut b[0])
    } else {
        let (a, b) = v.split_at_mut(i);
        (&mut b[0], &mut a[j])
    }
}

/// `v[new] = v[order[new]]`, through a reusable scratch buffer.
fn permute<T: Copy>(v: &mut Vec<T>, order: &[u32], scratch: &mut Vec<T>) {
    scratch.clear();
    scratch.extend(order.iter().map(|&o| v[o as usize]));
    std::mem::swap(v, scratch);
}
