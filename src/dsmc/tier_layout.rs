//! The two tiers' layout (`tiers.rs`): records by tier slot, the spare slots of each tier,
//! the collided particles waiting for their tier, and the moves between tiers.

use super::PairRule;
use super::batched::WINDOW;
use crate::geometry::{Vec3, norm2};

/// A particle's velocity, its state slot and its slot's stamp, in one 32-byte line share: a
/// move copies one record, a decision loads one line per particle, and the stamp a collision
/// reads is in the line it has just written.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub(super) struct Rec {
    pub(super) v: Vec3,
    from: u32,
    /// The slot's last attempt in the windows entered so far (`tiers::SlotStamps`): it belongs
    /// to the slot, not the particle, so a move leaves both slots' stamps in place.
    pub(super) stamp: u32,
}

/// A spare slot: every attempt on it is null (its `g^2` is NaN, never accepted).
const SPARE: Rec = Rec {
    v: [f64::NAN; 3],
    from: u32::MAX,
    stamp: 0,
};

impl super::Slot for Rec {
    #[inline(always)]
    fn vel(&mut self) -> &mut Vec3 {
        &mut self.v
    }
}

/// Spare slots of each tier for a layout with `fast` fast particles: a fast tier's count
/// wanders by about its square root over an advance, a cooling gas's falls.
pub(super) fn slack(fast: usize) -> usize {
    fast / 16 + 16
}

/// The two-tier layout (module doc).
#[derive(Clone, Debug, Default)]
pub(super) struct Tiers {
    /// Records by tier slot: slow `0..s_cap`, fast `s_cap..`; a spare slot holds [`SPARE`].
    pub(super) vel: Vec<Rec>,
    /// Scratch of [`Tiers::build`]: the fast particles' records.
    fast: Vec<Rec>,
    /// Spare slots of each tier (a stack).
    spare_slow: Vec<u32>,
    spare_fast: Vec<u32>,
    /// The first fast slot.
    pub(super) s_cap: usize,
    /// Particles moved between tiers (work counter).
    pub(super) moves: u64,
    /// Collided particles not yet put in their tiers.
    pub(super) pending: Pending,
}

/// The collided particles of a window not yet put in their tiers (at most the window's
/// [`WINDOW`] collisions' two each): slot and new speed squared.
#[derive(Clone, Debug)]
pub(super) struct Pending {
    slot: [usize; 2 * WINDOW],
    s2: [f64; 2 * WINDOW],
    pub(super) len: usize,
}

impl Default for Pending {
    fn default() -> Self {
        Self {
            slot: [0; 2 * WINDOW],
            s2: [0.0; 2 * WINDOW],
            len: 0,
        }
    }
}

impl Pending {
    /// Add a collided pair: slots i and j, new speeds squared `s`.
    #[inline(always)]
    pub(super) fn push(&mut self, i: usize, j: usize, s: [f64; 2]) {
        let q = self.len;
        (self.slot[q], self.slot[q + 1]) = (i, j);
        (self.s2[q], self.s2[q + 1]) = (s[0], s[1]);
        self.len = q + 2;
    }
}

/// Where a collided particle went.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Placed {
    /// It stays in its slot.
    Stays,
    /// It moved to a spare slot of the other tier (its old one is now spare).
    Moved,
    /// It must move to the fast tier, which has no spare slot: the layout must be rebuilt.
    Full,
}

impl Tiers {
    /// Lay out `vel` (state slots) with the slow bound `c2 = c^2` and `slack` spare slots per
    /// tier (None: [`slack`]).
    ///
    /// One pass: the slow particles go straight to their slots, the fast ones (a few percent)
    /// through a scratch list, each slot written once (not cleared first: at N = 1e5 that
    /// would be 3.2 MB more to write at every call).
    pub(super) fn build(&mut self, vel: &[Vec3], c2: f64, slack: Option<usize>) {
        assert!(
            vel.len() < u32::MAX as usize,
            "the tiers index slots by u32"
        );
        self.vel.clear();
        self.fast.clear();
        self.pending.len = 0;
        for (k, v) in vel.iter().enumerate() {
            let r = Rec {
                v: *v,
                from: k as u32,
                stamp: 0,
            };
            if norm2(*v) > c2 {
                self.fast.push(r);
            } else {
                self.vel.push(r);
            }
        }
        let (slow, fast) = (self.vel.len(), self.fast.len());
        let spare = slack.unwrap_or_else(|| self::slack(fast));
        self.s_cap = slow + spare;
        let len = self.s_cap + fast + spare;
        self.vel.reserve_exact(len - slow);
        self.vel.resize(self.s_cap, SPARE);
        self.vel.extend_from_slice(&self.fast);
        self.vel.resize(len, SPARE);
        self.spare_slow.clear();
        self.spare_slow
            .extend((slow..self.s_cap).rev().map(|k| k as u32));
        self.spare_fast.clear();
        self.spare_fast
            .extend((self.s_cap + fast..len).rev().map(|k| k as u32));
    }

    /// Put the pending particles in their tiers for the slow bound `c2`, in the order they
    /// collided; false where one must move to a full fast tier (the layout must be rebuilt).
    ///
    /// Which of them change tier is found first for all without a branch (a slow one above c,
    /// a fast one at most c: about one in eight), then only those are placed: a branch on each
    /// particle's speed was mispredicted at every move.
    #[inline(always)]
    pub(super) fn flush(&mut self, c2: f64) -> bool {
        let mut ok = true;
        let p = &self.pending;
        let mut change = 0u64;
        for q in 0..p.len {
            change |= u64::from((p.slot[q] < self.s_cap) == (p.s2[q] > c2)) << q;
        }
        while change != 0 && ok {
            let q = change.trailing_zeros() as usize;
            let (k, s2) = (self.pending.slot[q], self.pending.s2[q]);
            change &= change - 1;
            let placed = Self::place(
                &mut self.vel,
                &mut self.spare_slow,
                &mut self.spare_fast,
                self.s_cap,
                k,
                s2,
                c2,
            );
            ok = placed != Placed::Full;
            self.moves += u64::from(placed == Placed::Moved);
        }
        self.pending.len = 0;
        ok
    }

    /// Copy the velocities back to their state slots.
    pub(super) fn write_back(&self, vel: &mut [Vec3]) {
        for r in &self.vel {
            if r.from != u32::MAX {
                vel[r.from as usize] = r.v;
            }
        }
    }

    /// The pair rule of the layout: slow slots weigh 1, fast ones 2.
    pub(super) fn rule(&self) -> PairRule {
        let t = self.vel.len();
        PairRule {
            n_i: 2 * t - self.s_cap,
            split: self.s_cap,
            n_j: t - 1,
            timed: false,
        }
    }

    /// Put the particle in slot k, of new speed squared `s2`, in its tier for the slow bound
    /// `c2 = c^2` (of a layout `vel` with its spare stacks and first fast slot `s_cap`).
    #[inline(always)]
    fn place(
        vel: &mut [Rec],
        spare_slow: &mut Vec<u32>,
        spare_fast: &mut Vec<u32>,
        s_cap: usize,
        k: usize,
        s2: f64,
        c2: f64,
    ) -> Placed {
        let (from, to) = if k < s_cap {
            if s2 <= c2 {
                return Placed::Stays;
            }
            (spare_slow, spare_fast)
        } else {
            if s2 > c2 {
                return Placed::Stays;
            }
            (spare_fast, spare_slow)
        };
        let Some(d) = to.pop() else {
            // A fast particle may stay where it is; a slow one may not.
            return if k < s_cap {
                Placed::Full
            } else {
                Placed::Stays
            };
        };
        from.push(k as u32);
        let d = d as usize;
        let (stamp_d, stamp_k) = (vel[d].stamp, vel[k].stamp);
        vel[d] = Rec {
            stamp: stamp_d,
            ..vel[k]
        };
        vel[k] = Rec {
            stamp: stamp_k,
            ..SPARE
        };
        Placed::Moved
    }
}
