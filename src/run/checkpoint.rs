//! Checkpoints of a task: the exact state plus the task's progress, so that a resumed run gives
//! the same numbers bit for bit (the noise is counter-based, so no generator state is needed).
//!
//! Layout (little endian): `GRANCKPT` (8 bytes), format version (u32), metadata length (u64),
//! metadata (JSON: scene text, seed, e, progress), N (u64), positions (3N f64), velocities
//! (3N f64), ids (N u32), CRC-32 of everything before it (u32). Anything else is refused with
//! an error naming the file and the defect.

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

use crate::geometry::{PeriodicBox, Vec3};
use crate::state::State;

const MAGIC: &[u8; 8] = b"GRANCKPT";
/// Checkpoint format version. 2: heated runs sample in the middle of a step (a version-1
/// checkpoint would resume with samples of the other kind).
pub const FORMAT: u32 = 2;

/// Everything but the particle arrays.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Meta<P> {
    /// Crate version that wrote it.
    pub program_version: String,
    /// The resolved scene as TOML; a resume under another scene is refused.
    pub scene: String,
    pub box_length: f64,
    pub time: f64,
    pub collisions: u64,
    pub energy_dissipated: f64,
    /// Task-specific progress (samples so far, step counter, ...).
    pub progress: P,
}

/// Write a checkpoint atomically.
pub fn save<P: Serialize>(path: &Path, scene: &str, state: &State, progress: &P) -> Result<()> {
    let meta = Meta {
        program_version: env!("CARGO_PKG_VERSION").to_string(),
        scene: scene.to_string(),
        box_length: state.bbox.length,
        time: state.time,
        collisions: state.collisions,
        energy_dissipated: state.energy_dissipated,
        progress,
    };
    let json = serde_json::to_vec(&meta)?;
    let n = state.len();
    let mut out = Vec::with_capacity(32 + json.len() + n * 52);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT.to_le_bytes());
    out.extend_from_slice(&(json.len() as u64).to_le_bytes());
    out.extend_from_slice(&json);
    out.extend_from_slice(&(n as u64).to_le_bytes());
    for arr in [&state.pos, &state.vel] {
        for v in arr.iter() {
            for x in v {
                out.extend_from_slice(&x.to_le_bytes());
            }
        }
    }
    for id in &state.id {
        out.extend_from_slice(&id.to_le_bytes());
    }
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    crate::formats::files::write_atomic(path, &out)
}

/// Read a checkpoint written under `scene` (TOML text), refusing a damaged file, another
/// format version or another scene.
pub fn load<P: for<'de> Deserialize<'de>>(path: &Path, scene: &str) -> Result<(State, P)> {
    let bytes =
        std::fs::read(path).with_context(|| format!("reading checkpoint {}", path.display()))?;
    let fail = |what: &str| -> anyhow::Error {
        anyhow::anyhow!(
            "checkpoint {} is unusable: {what}; delete it (the task then restarts from its beginning) or restore an intact copy",
            path.display()
        )
    };
    if bytes.len() < 28 || &bytes[..8] != MAGIC {
        return Err(fail(
            "not a granular checkpoint (bad magic or truncated header)",
        ));
    }
    let (body, tail) = bytes.split_at(bytes.len() - 4);
    let crc = u32::from_le_bytes(tail.try_into().expect("4 bytes"));
    if crc32fast::hash(body) != crc {
        return Err(fail("checksum mismatch (truncated or edited)"));
    }
    let mut r = Reader { buf: body, at: 8 };
    let format = r.u32().ok_or_else(|| fail("truncated"))?;
    if format != FORMAT {
        return Err(fail(&format!(
            "format version {format}, this build reads {FORMAT}"
        )));
    }
    let len = r.u64().ok_or_else(|| fail("truncated"))? as usize;
    let json = r.bytes(len).ok_or_else(|| fail("truncated metadata"))?;
    let meta: Meta<P> =
        serde_json::from_slice(json).map_err(|e| fail(&format!("metadata: {e}")))?;
    if meta.scene != scene {
        bail!(
            "checkpoint {} was written by a different scene than the one given; resume with the scene stored in its run directory (scene.toml), or use --force to start the run afresh",
            path.display()
        );
    }
    let n = r.u64().ok_or_else(|| fail("truncated"))? as usize;
    if r.buf.len() - r.at != n * 52 {
        return Err(fail(&format!("particle data does not match N = {n}")));
    }
    let mut vec3s =
        |count: usize| -> Vec<Vec3> { (0..count).map(|_| [r.f64(), r.f64(), r.f64()]).collect() };
    let pos = vec3s(n);
    let vel = vec3s(n);
    let id: Vec<u32> = (0..n).map(|_| r.u32().expect("length checked")).collect();
    let state = State {
        bbox: PeriodicBox::new(meta.box_length),
        pos,
        vel,
        id,
        time: meta.time,
        collisions: meta.collisions,
        energy_dissipated: meta.energy_dissipated,
    };
    Ok((state, meta.progress))
}

struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn bytes(&mut self, n: usize) -> Option<&'a [u8]> {
        let s = self.buf.get(self.at..self.at.checked_add(n)?)?;
        self.at += n;
        Some(s)
    }
    fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.bytes(4)?.try_into().ok()?))
    }
    fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.bytes(8)?.try_into().ok()?))
    }
    fn f64(&mut self) -> f64 {
        f64::from_le_bytes(
            self.bytes(8)
                .expect("length checked")
                .try_into()
                .expect("8 bytes"),
        )
    }
}
