//! The state file: a saved [`SystemState`] (with the preparation record) that can be loaded as a
//! preparation or to resume a run, bit-identically.
//!
//! Format, version 1 (all integers and floats little-endian):
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `ARRESTST` |
//! | 4 | format version (u32, = 1) |
//! | 8 | header length H (u64) |
//! | H | header: UTF-8 JSON with `params`, `lx`, `counts` [N, N_bottom, N_top], `walls`, `drive`, `time`, `steps`, `accumulated_strain`, `pairs`, `frictional`, `preparation` and, in checkpoints, `run` (the run's progress) |
//! | 40·T | pose (x, y, θ, cos θ, sin θ) of the T = N + N_bottom + N_top particles (f64; the direction is integrated alongside θ, so both are stored) |
//! | 8·T, 8·T | major and minor semi-axes a, b |
//! | 8·W, 8·W | wall particles' base x and image shift (W = N_bottom + N_top) |
//! | 16·T | (x, y) at the last pair-list rebuild |
//! | 16·P | pairs: (i: u32, j: u32, shift: f64) |
//! | 16·P | warm starts: two f64 words (in contact: the normal; apart: λ and NaN) |
//! | 8·P | tangential springs ξ (only if `frictional`) |
//! | 8 | FNV-1a 64 hash of all preceding bytes |
//!
//! Floats in the JSON header are written in their shortest exact form, so every value round
//! trips bit for bit. Files are written to a temporary name and renamed into place, so a reader
//! (or a killed writer) never sees a partial file.

use crate::core::geometry::narrow_phase::PairWarmStart;
use crate::core::hash::fnv1a;
use crate::core::preparation::PreparationRecord;
use crate::core::{DriveState, ModelParams, Pose, SystemState, WallState};
use anyhow::{Context, Result, bail, ensure};
use serde::{Deserialize, Serialize};
use std::fs;
use std::io::Write;
use std::path::Path;

const MAGIC: &[u8; 8] = b"ARRESTST";
/// Current format version (3: the angles at the last rebuild; 2: 16-byte packed warm starts;
/// version-1 files had 25 bytes per pair).
pub const VERSION: u32 = 3;
/// The previous version, still read: it has no angles at the last rebuild (taken as the current
/// angles, which is safe because its pair list is the unpruned one).
const VERSION_WITHOUT_REF_THETA: u32 = 2;

#[derive(Serialize, Deserialize)]
struct Header {
    params: ModelParams,
    lx: f64,
    counts: [usize; 3],
    walls: Option<WallState>,
    drive: DriveState,
    time: f64,
    steps: u64,
    accumulated_strain: f64,
    pairs: usize,
    frictional: bool,
    preparation: Option<PreparationRecord>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    run: Option<serde_json::Value>,
}

/// A state with its preparation record.
#[derive(Clone, Debug, PartialEq)]
pub struct StateFile {
    /// The system's persistent state.
    pub state: SystemState,
    /// How it was prepared (None for states not made by a preparation).
    pub preparation: Option<PreparationRecord>,
    /// A run's progress (checkpoints only).
    pub run: Option<serde_json::Value>,
}

fn put_f64s(out: &mut Vec<u8>, values: impl IntoIterator<Item = f64>) {
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// Encode a state file to bytes.
pub fn encode(file: &StateFile) -> Result<Vec<u8>> {
    let s = &file.state;
    let header = Header {
        params: s.params.clone(),
        lx: s.lx,
        counts: s.counts,
        walls: s.walls,
        drive: s.drive,
        time: s.time,
        steps: s.steps,
        accumulated_strain: s.accumulated_strain,
        pairs: s.pairs.len(),
        frictional: !s.springs.is_empty() || s.params.friction > 0.0,
        preparation: file.preparation.clone(),
        run: file.run.clone(),
    };
    let json = serde_json::to_vec(&header).context("encoding the state header")?;
    let mut out = Vec::with_capacity(64 + json.len() + 80 * s.pose.len() + 64 * s.pairs.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&(json.len() as u64).to_le_bytes());
    out.extend_from_slice(&json);
    put_f64s(&mut out, s.pose.iter().flat_map(|p| [p.x, p.y, p.theta, p.cos, p.sin]));
    put_f64s(&mut out, s.a.iter().cloned());
    put_f64s(&mut out, s.b.iter().cloned());
    put_f64s(&mut out, s.wall_base_x.iter().cloned());
    put_f64s(&mut out, s.wall_image.iter().cloned());
    put_f64s(&mut out, s.ref_pos.iter().flat_map(|p| [p.0, p.1]));
    put_f64s(&mut out, s.ref_theta.iter().cloned());
    for &(i, j, shift) in &s.pairs {
        out.extend_from_slice(&i.to_le_bytes());
        out.extend_from_slice(&j.to_le_bytes());
        out.extend_from_slice(&shift.to_le_bytes());
    }
    for w in &s.warm {
        put_f64s(&mut out, w.to_words());
    }
    if header.frictional {
        ensure!(s.springs.len() == s.pairs.len(), "frictional state without one spring per pair");
        put_f64s(&mut out, s.springs.iter().cloned());
    }
    let hash = fnv1a(&out);
    out.extend_from_slice(&hash.to_le_bytes());
    Ok(out)
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            bail!("truncated state file (needed {n} more bytes at offset {})", self.at)
        };
        let slice = &self.bytes[self.at..end];
        self.at = end;
        Ok(slice)
    }
    fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into()?))
    }
    fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into()?))
    }
    fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into()?))
    }
    fn f64s(&mut self, n: usize) -> Result<Vec<f64>> {
        (0..n).map(|_| self.f64()).collect()
    }
}

/// Decode a state file.
pub fn decode(bytes: &[u8]) -> Result<StateFile> {
    ensure!(bytes.len() >= 28 && &bytes[..8] == MAGIC, "not an arrest state file (bad magic)");
    let body = &bytes[..bytes.len() - 8];
    let stored = u64::from_le_bytes(bytes[bytes.len() - 8..].try_into()?);
    ensure!(fnv1a(body) == stored, "state file is corrupt (checksum mismatch)");
    let mut r = Reader { bytes: body, at: 8 };
    let version = r.u32()?;
    ensure!(
        version == VERSION || version == VERSION_WITHOUT_REF_THETA,
        "state file version {version} is not supported (this build reads versions {VERSION_WITHOUT_REF_THETA} and {VERSION})"
    );
    let hlen = r.u64()? as usize;
    let header: Header =
        serde_json::from_slice(r.take(hlen)?).context("reading the state header")?;
    let [n, nb, nt] = header.counts;
    let total = n + nb + nt;
    let nw = nb + nt;
    let np = header.pairs;
    let raw = r.f64s(5 * total)?;
    let pose: Vec<Pose> = raw
        .chunks(5)
        .map(|c| Pose { x: c[0], y: c[1], theta: c[2], cos: c[3], sin: c[4] })
        .collect();
    let a = r.f64s(total)?;
    let b = r.f64s(total)?;
    let wall_base_x = r.f64s(nw)?;
    let wall_image = r.f64s(nw)?;
    let raw = r.f64s(2 * total)?;
    let ref_pos = raw.chunks(2).map(|c| (c[0], c[1])).collect();
    let ref_theta = if version == VERSION_WITHOUT_REF_THETA {
        pose.iter().map(|p| p.theta).collect()
    } else {
        r.f64s(total)?
    };
    let mut pairs = Vec::with_capacity(np);
    for _ in 0..np {
        let i = r.u32()?;
        let j = r.u32()?;
        pairs.push((i, j, r.f64()?));
    }
    let mut warm = Vec::with_capacity(np);
    for _ in 0..np {
        let a = r.f64()?;
        let b = r.f64()?;
        warm.push(PairWarmStart::from_words([a, b]));
    }
    let springs = if header.frictional { r.f64s(np)? } else { Vec::new() };
    ensure!(r.at == body.len(), "state file has {} unexpected trailing bytes", body.len() - r.at);
    let state = SystemState {
        params: header.params,
        lx: header.lx,
        counts: header.counts,
        pose,
        a,
        b,
        wall_base_x,
        wall_image,
        walls: header.walls,
        drive: header.drive,
        time: header.time,
        steps: header.steps,
        accumulated_strain: header.accumulated_strain,
        pairs,
        ref_pos,
        ref_theta,
        warm,
        springs,
    };
    Ok(StateFile { state, preparation: header.preparation, run: header.run })
}

/// Write bytes to `path` atomically (temporary file in the same directory, fsync, rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().context("state path has no file name")?.to_string_lossy();
    let tmp = dir.join(format!(".{name}.tmp"));
    {
        let mut f =
            fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        f.write_all(bytes).with_context(|| format!("writing {}", tmp.display()))?;
        f.sync_all().with_context(|| format!("syncing {}", tmp.display()))?;
    }
    fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    Ok(())
}

/// Save a state file atomically.
pub fn save(path: &Path, file: &StateFile) -> Result<()> {
    write_atomic(path, &encode(file)?)
}

/// A cache entry at `path`, if there is one that can be read. One that cannot (another
/// version's format, or damaged) is reported on stderr and treated as missing, so that the
/// caller prepares the state again and replaces it.
pub fn load_cached(path: &Path) -> Option<StateFile> {
    if !path.exists() {
        return None;
    }
    load(path).map_err(|e| eprintln!("warning: {e:#}; preparing it again")).ok()
}

/// Load a state file.
pub fn load(path: &Path) -> Result<StateFile> {
    let bytes = fs::read(path).with_context(|| format!("reading state file {}", path.display()))?;
    decode(&bytes).with_context(|| format!("in state file {}", path.display()))
}
