//! Particle snapshots in extended XYZ, the text format that OVITO and ASE read
//! (`docs/snapshots.md`).
//!
//! A file holds one frame:
//!
//! ```text
//! 4000
//! Lattice="29.876 0 0 0 29.876 0 0 0 29.876" Properties=species:S:1:pos:R:3:velo:R:3 Time=12.5 tau=40.0005 e=0.8 pbc="T T T"
//! X 1.2345678901234567e1 3e0 2.875e1 -1.25e-1 4.4e-2 9.1e-3
//! ...
//! ```
//!
//! (numbers shortened here; the files carry all the digits a round trip needs).
//!
//! then one line per particle in id order (`0..N`): the species `X`, the position wrapped into
//! `[0, L)^3` and the velocity in the centre-of-mass frame (the mean velocity subtracted), every
//! number in Rust's shortest round-trip form (`{:e}`), so parsing the text gives back the f64
//! bits. The header values are shortest round-trip decimals (`{}`): `Lattice` is `L 0 0 0 L 0
//! 0 0 L` for the box side L, `Time` is the time since the switch to the
//! inelastic run, `tau` the collisions per particle since the switch and `e` the coefficient of
//! restitution. A path ending in `.gz` is written (and read) gzip-compressed.
//!
//! ```no_run
//! # fn main() -> anyhow::Result<()> {
//! use granular::snapshot::{FrameInfo, read_xyz, write_xyz};
//! let state = granular::init::initial_state(&granular::scene::Scene::preset("cooling")?.init_config(1))?;
//! let info = FrameInfo { time: 0.0, tau: 0.0, restitution: 1.0, velocity_unit: 1.0 };
//! write_xyz("frame.xyz".as_ref(), &state, &info)?;
//! let frame = read_xyz("frame.xyz".as_ref())?;
//! assert_eq!(frame.pos.len(), state.len());
//! # Ok(())
//! # }
//! ```

use std::fmt::Write as _;
use std::io::{Read, Write};
use std::path::Path;

use anyhow::{Context, Result, bail, ensure};

use crate::formats::files::write_atomic;
use crate::geometry::Vec3;
use crate::state::State;

/// The species name of every particle (one kind of grain): `X`, the dummy element, which ASE
/// accepts (it refuses names that are not elements) and OVITO shows as a particle type.
pub const SPECIES: &str = "X";
/// The `Properties` of every frame.
pub const PROPERTIES: &str = "species:S:1:pos:R:3:velo:R:3";

/// What the header of a frame records besides the box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameInfo {
    /// Time since the switch (physical units), the header's `Time`.
    pub time: f64,
    /// Collisions per particle since the switch, the header's `tau`.
    pub tau: f64,
    /// Coefficient of restitution e.
    pub restitution: f64,
    /// Physical velocity per simulated velocity (free cooling rescales the simulated
    /// velocities; 1 otherwise): the file holds `velocity_unit * v`.
    pub velocity_unit: f64,
}

/// One frame read back by [`read_xyz`] or [`parse_xyz`].
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Box side L (the diagonal of `Lattice`).
    pub box_length: f64,
    /// `Time`, `tau` and `e` of the header (`velocity_unit` is 1: the velocities are physical).
    pub info: FrameInfo,
    /// Positions, index = particle id.
    pub pos: Vec<Vec3>,
    /// Velocities, index = particle id.
    pub vel: Vec<Vec3>,
}

/// `x` wrapped into `[0, L)`: unchanged when already inside, so the bits of a wrapped position
/// survive; a tiny negative `x` whose image would round up to `L` becomes 0.
pub fn wrap(x: f64, length: f64) -> f64 {
    let w = x.rem_euclid(length);
    if w >= length { 0.0 } else { w }
}

/// The frame of `state` as extended XYZ text (see the module documentation).
///
/// Fails if the ids of `state` are not a permutation of `0..N`.
pub fn xyz_text(state: &State, info: &FrameInfo) -> Result<String> {
    let n = state.len();
    let mut slot_of = vec![usize::MAX; n];
    for (slot, &id) in state.id.iter().enumerate() {
        let id = id as usize;
        ensure!(
            id < n && slot_of[id] == usize::MAX,
            "particle ids are not a permutation of 0..{n} (id {id} at slot {slot})"
        );
        slot_of[id] = slot;
    }
    let mut mean = [0.0; 3];
    for v in &state.vel {
        for k in 0..3 {
            mean[k] += v[k];
        }
    }
    for m in &mut mean {
        *m /= n.max(1) as f64;
    }
    let l = state.bbox.length;
    let mut out = String::with_capacity(200 + n * 150);
    out.push_str(&format!("{n}\n"));
    out.push_str(&format!(
        "Lattice=\"{l} 0 0 0 {l} 0 0 0 {l}\" Properties={PROPERTIES} Time={} tau={} e={} pbc=\"T T T\"\n",
        info.time, info.tau, info.restitution
    ));
    for &slot in &slot_of {
        let (x, v) = (state.pos[slot], state.vel[slot]);
        out.push_str(SPECIES);
        for c in x {
            write!(out, " {:e}", wrap(c, l)).expect("writing to a String");
        }
        for (c, m) in v.iter().zip(mean) {
            write!(out, " {:e}", info.velocity_unit * (c - m)).expect("writing to a String");
        }
        out.push('\n');
    }
    Ok(out)
}

/// Write the frame of `state` to `path` atomically (a temporary sibling renamed into place);
/// gzip-compressed when the path ends in `.gz`.
pub fn write_xyz(path: &Path, state: &State, info: &FrameInfo) -> Result<()> {
    let text = xyz_text(state, info)?;
    let bytes = if is_gz(path) {
        let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
        enc.write_all(text.as_bytes())?;
        enc.finish()?
    } else {
        text.into_bytes()
    };
    write_atomic(path, &bytes).with_context(|| format!("writing snapshot {}", path.display()))
}

fn is_gz(path: &Path) -> bool {
    path.extension().is_some_and(|e| e == "gz")
}

/// Read the first frame of an extended XYZ file written by [`write_xyz`] (`.gz` decompressed).
pub fn read_xyz(path: &Path) -> Result<Frame> {
    let file = std::fs::File::open(path)
        .with_context(|| format!("reading snapshot {}", path.display()))?;
    let mut text = String::new();
    if is_gz(path) {
        flate2::read::MultiGzDecoder::new(file).read_to_string(&mut text)
    } else {
        std::io::BufReader::new(file).read_to_string(&mut text)
    }
    .with_context(|| format!("reading snapshot {}", path.display()))?;
    parse_xyz(&text).with_context(|| format!("snapshot {}", path.display()))
}

/// The `key=value` pairs of an extended XYZ comment line (values may be double-quoted).
pub fn header_pairs(line: &str) -> Result<Vec<(String, String)>> {
    let mut pairs = Vec::new();
    let mut rest = line.trim_start();
    while !rest.is_empty() {
        let eq = rest
            .find('=')
            .with_context(|| format!("header: `{rest}` is not key=value"))?;
        let key = rest[..eq].trim().to_string();
        rest = &rest[eq + 1..];
        let value = if let Some(quoted) = rest.strip_prefix('"') {
            let end = quoted
                .find('"')
                .with_context(|| format!("header: unterminated quote after {key}="))?;
            rest = &quoted[end + 1..];
            quoted[..end].to_string()
        } else {
            let end = rest.find(char::is_whitespace).unwrap_or(rest.len());
            let v = rest[..end].to_string();
            rest = &rest[end..];
            v
        };
        pairs.push((key, value));
        rest = rest.trim_start();
    }
    Ok(pairs)
}

/// Parse the first frame of extended XYZ text with this module's `Properties` and a cubic
/// `Lattice`; errors name the line.
pub fn parse_xyz(text: &str) -> Result<Frame> {
    let mut lines = text.lines();
    let n: usize = lines
        .next()
        .context("empty file")?
        .trim()
        .parse()
        .context("line 1: not a particle count")?;
    let pairs = header_pairs(lines.next().context("line 2 (header) missing")?)?;
    let get = |key: &str| {
        pairs
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(key))
            .map(|(_, v)| v.as_str())
            .with_context(|| format!("header: no {key}="))
    };
    let num = |key: &str| -> Result<f64> {
        get(key)?
            .parse()
            .with_context(|| format!("header: {key} is not a number"))
    };
    let props = get("Properties")?;
    ensure!(
        props == PROPERTIES,
        "header: Properties={props}, expected {PROPERTIES}"
    );
    let lattice: Vec<f64> = get("Lattice")?
        .split_whitespace()
        .map(str::parse)
        .collect::<Result<_, _>>()
        .context("header: Lattice is not 9 numbers")?;
    ensure!(
        lattice.len() == 9
            && lattice[0] > 0.0
            && lattice[0] == lattice[4]
            && lattice[0] == lattice[8]
            && [1, 2, 3, 5, 6, 7].iter().all(|&i| lattice[i] == 0.0),
        "header: Lattice is not a cube L 0 0 0 L 0 0 0 L"
    );
    let info = FrameInfo {
        time: num("Time")?,
        tau: num("tau")?,
        restitution: num("e")?,
        velocity_unit: 1.0,
    };
    let mut pos = Vec::with_capacity(n);
    let mut vel = Vec::with_capacity(n);
    for i in 0..n {
        let line_no = i + 3;
        let line = lines
            .next()
            .with_context(|| format!("line {line_no}: missing ({n} particles announced)"))?;
        let mut fields = line.split_whitespace();
        fields
            .next()
            .with_context(|| format!("line {line_no}: empty"))?;
        let v: Vec<f64> = fields
            .map(str::parse)
            .collect::<Result<_, _>>()
            .with_context(|| format!("line {line_no}: not numbers"))?;
        if v.len() != 6 {
            bail!("line {line_no}: {} numbers, expected 6", v.len());
        }
        pos.push([v[0], v[1], v[2]]);
        vel.push([v[3], v[4], v[5]]);
    }
    Ok(Frame {
        box_length: lattice[0],
        info,
        pos,
        vel,
    })
}
