//! FMU states (fmi2GetFMUstate and its relatives): a snapshot of everything a later call reads, and
//! its serialized form.
//!
//! A snapshot is a copy of the model (parameters, inputs, outputs and the simulation: particles,
//! contact histories, neighbour list, walls, monitor, step counts) and of the instance's own
//! bookkeeping (calling-sequence state, time, start and stop time, pending initialization). It
//! holds no thread pool: a world's executor is not state, and a restored world runs on the pool of
//! the instance it is restored into.
//!
//! The serialized form is one frame, all integers little-endian:
//!
//! | offset          | size | content                                                   |
//! |-----------------|------|-----------------------------------------------------------|
//! | 0               | 8    | magic number `MAGIC`                                      |
//! | 8               | 4    | format version (`FORMAT_VERSION`)                         |
//! | 12              | 8    | total length of the frame in bytes                        |
//! | 20              | 4    | length g of the GUID                                      |
//! | 24              | 8    | length p of the payload                                   |
//! | 32              | g    | the model's GUID (UTF-8)                                  |
//! | 32 + g          | p    | the payload: the snapshot in postcard's wire format       |
//! | 32 + g + p      | 4    | CRC-32 (IEEE) of every byte before it                     |
//!
//! `decode` checks these in that order and names the first that fails; it never reads past the
//! slice it is given, and a payload that decodes is checked for the structural invariants that the
//! DEM kernel relies on (array lengths, indices in range) before it is accepted.

use serde::{Deserialize, Serialize};

use crate::dem::world::World;
use crate::fmi2::state::State;
use crate::model::Model;
use crate::variables;

/// "DSMFMUST": DemStepMonitor FMU state.
pub const MAGIC: [u8; 8] = *b"DSMFMUST";
/// Raised whenever the payload's layout changes (any field added, removed or reordered in the
/// serialized structures).
pub const FORMAT_VERSION: u32 = 2;
/// Bytes before the GUID.
pub const HEADER_LEN: usize = 32;
/// Bytes of the trailing checksum.
pub const CHECKSUM_LEN: usize = 4;

/// Everything of an instance that a state restores.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Snapshot {
    pub model: Model,
    pub state: State,
    pub time: f64,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    pub dirty: bool,
    pub init_warnings: Vec<String>,
    pub failure_cause: Option<String>,
}

/// The frame around a payload, with a GUID and a version of the caller's choice (tests write
/// frames of other FMUs and versions with it).
pub fn frame(guid: &str, version: u32, payload: &[u8]) -> Vec<u8> {
    let total = HEADER_LEN + guid.len() + payload.len() + CHECKSUM_LEN;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&(total as u64).to_le_bytes());
    out.extend_from_slice(&(guid.len() as u32).to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(guid.as_bytes());
    out.extend_from_slice(payload);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    debug_assert_eq!(out.len(), total);
    out
}

/// Recompute the checksum of a frame in place (tests and the fuzz target alter a frame's bytes and
/// then make its checksum right again, to reach the checks behind it). Frames shorter than a
/// checksum are left alone.
pub fn fix_checksum(blob: &mut [u8]) {
    if blob.len() >= CHECKSUM_LEN {
        let end = blob.len() - CHECKSUM_LEN;
        let crc = crc32fast::hash(&blob[..end]);
        blob[end..].copy_from_slice(&crc.to_le_bytes());
    }
}

/// The serialized form of a snapshot.
pub fn encode(s: &Snapshot) -> Result<Vec<u8>, String> {
    let payload = postcard::to_allocvec(s).map_err(|e| format!("the state could not be serialized: {e}"))?;
    Ok(frame(variables::GUID, FORMAT_VERSION, &payload))
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

/// A snapshot from its serialized form, or the cause why the bytes are not one of this FMU.
pub fn decode(blob: &[u8]) -> Result<Snapshot, String> {
    let size = blob.len();
    let min = HEADER_LEN + CHECKSUM_LEN;
    if size == 0 {
        return Err("the serialized state is empty (size = 0)".into());
    }
    let head = &blob[..size.min(MAGIC.len())];
    if head != &MAGIC[..head.len()] {
        return Err(format!(
            "not a serialized state of {}: it starts with bytes {:02x?}, not with the magic number \"{}\"",
            variables::MODEL_IDENTIFIER,
            head,
            String::from_utf8_lossy(&MAGIC)
        ));
    }
    if size < min {
        return Err(format!("truncated: {size} bytes, shorter than the frame's header and checksum ({min} bytes)"));
    }
    let version = u32_at(blob, 8);
    if version != FORMAT_VERSION {
        return Err(format!(
            "format version {version}: this binary of {} reads version {FORMAT_VERSION} only (the state was written by another version of the FMU, or is corrupted)",
            variables::MODEL_IDENTIFIER
        ));
    }
    let total = u64_at(blob, 12);
    if (size as u64) < total {
        return Err(format!("truncated: {size} bytes, but the frame says it is {total} bytes long"));
    }
    if (size as u64) > total {
        return Err(format!(
            "too long: {size} bytes, but the frame says it is {total} bytes long ({} bytes too many)",
            size as u64 - total
        ));
    }
    let guid_len = u32_at(blob, 20) as u64;
    let payload_len = u64_at(blob, 24);
    let parts =
        (HEADER_LEN as u64).checked_add(guid_len).and_then(|x| x.checked_add(payload_len)).and_then(|x| x.checked_add(CHECKSUM_LEN as u64));
    if parts != Some(total) {
        return Err(format!(
            "the part lengths do not add up: header {HEADER_LEN} + GUID {guid_len} + payload {payload_len} + checksum {CHECKSUM_LEN} bytes is not the total length {total}"
        ));
    }
    let end = size - CHECKSUM_LEN;
    let stored = u32_at(blob, end);
    let computed = crc32fast::hash(&blob[..end]);
    if stored != computed {
        return Err(format!("checksum mismatch (stored 0x{stored:08x}, computed 0x{computed:08x}): the serialized state is corrupted"));
    }
    let guid_end = HEADER_LEN + guid_len as usize;
    let guid = &blob[HEADER_LEN..guid_end];
    if guid != variables::GUID.as_bytes() {
        return Err(format!(
            "the state belongs to another FMU: GUID \"{}\", this FMU has \"{}\"",
            String::from_utf8_lossy(guid),
            variables::GUID
        ));
    }
    let payload = &blob[guid_end..end];
    let (snapshot, rest): (Snapshot, &[u8]) =
        postcard::take_from_bytes(payload).map_err(|e| format!("the payload does not decode as a state of this format version: {e}"))?;
    if !rest.is_empty() {
        return Err(format!("the payload has {} bytes after the state", rest.len()));
    }
    check_snapshot(&snapshot)?;
    Ok(snapshot)
}

/// The structural invariants of a decoded snapshot (the DEM kernel indexes its arrays with the
/// lists' entries and does not check them again).
pub fn check_snapshot(s: &Snapshot) -> Result<(), String> {
    if matches!(s.state, State::Fatal | State::StepInProgress) {
        return Err(format!("the state is in calling-sequence state {}, which no FMU state is taken in", s.state.name()));
    }
    if let Some(sim) = &s.model.sim {
        check_world(&sim.world).map_err(|e| format!("inconsistent simulation state: {e}"))?;
    }
    Ok(())
}

fn ordered_bounds(name: &str, v: &[u32], first: usize, last: usize) -> Result<(), String> {
    if v.first().map(|&x| x as usize) != Some(first) || v.last().map(|&x| x as usize) != Some(last) {
        return Err(format!("{name} must run from {first} to {last}"));
    }
    if v.windows(2).any(|w| w[0] > w[1]) {
        return Err(format!("{name} is not ascending"));
    }
    Ok(())
}

/// Array lengths and indices of a world.
pub fn check_world(w: &World) -> Result<(), String> {
    let p = &w.particles;
    let n = p.x.len();
    if n > u32::MAX as usize / 2 {
        return Err(format!("{n} particles"));
    }
    let lens = [
        ("v", p.v.len()),
        ("omega", p.omega.len()),
        ("f", p.f.len()),
        ("torque", p.torque.len()),
        ("radius", p.radius.len()),
        ("mass", p.mass.len()),
        ("inv_mass", p.inv_mass.len()),
        ("inv_inertia", p.inv_inertia.len()),
        ("material", p.material.len()),
        ("id", p.id.len()),
        ("x_build", w.neighbor.x_build.len()),
        ("wrap", w.neighbor.wrap.len()),
    ];
    for (name, len) in lens {
        if len != n {
            return Err(format!("{name} has {len} entries for {n} particles"));
        }
    }
    // The end-of-step estimates exist exactly with the second-order integrator.
    let ends = if w.integrator() == crate::dem::integrator::Integrator::SecondOrder { n } else { 0 };
    for (name, len) in [("v_end", p.v_end.len()), ("omega_end", p.omega_end.len())] {
        if len != ends {
            return Err(format!("{name} has {len} entries for {n} particles with the {} integrator", w.integrator().name()));
        }
    }
    let m = w.materials.materials.len();
    if w.materials.pairs.len() != m * m {
        return Err(format!("{} pair entries for {m} materials", w.materials.pairs.len()));
    }
    if let Some(k) = p.material.iter().position(|&t| t as usize >= m) {
        return Err(format!("particle {k} has material {} of {m}", p.material[k]));
    }
    let nw = w.walls.len();
    if let Some(k) = w.walls.iter().position(|wall| wall.material as usize >= m) {
        return Err(format!("wall {k} has material {} of {m}", w.walls[k].material));
    }
    if w.walls.iter().filter(|wall| wall.driven).count() > 1 {
        return Err("more than one driven wall".into());
    }
    match w.driven_wall {
        Some(k) if k >= nw || !w.walls[k].driven => return Err(format!("driven wall {k} is not a driven wall of {nw}")),
        None if w.walls.iter().any(|wall| wall.driven) => return Err("a driven wall that the world does not drive".into()),
        _ => {}
    }
    let nl = &w.neighbor;
    ordered_bounds("the pair list's start", &nl.start, 0, nl.partner.len())?;
    if nl.start.len() != n + 1 {
        return Err(format!("the pair list's start has {} entries for {n} particles", nl.start.len()));
    }
    if nl.owner.len() != nl.partner.len() {
        return Err(format!("{} pair owners for {} pairs", nl.owner.len(), nl.partner.len()));
    }
    for i in 0..n {
        for k in nl.start[i] as usize..nl.start[i + 1] as usize {
            let j = nl.partner[k] as usize;
            if nl.owner[k] as usize != i || j <= i || j >= n {
                return Err(format!("pair {k} ({}, {j}) is not a pair of particle {i} with a later particle of {n}", nl.owner[k]));
            }
        }
    }
    if let Some(&(i, k)) = nl.wall_pairs.iter().find(|&&(i, k)| i as usize >= n || k as usize >= nw) {
        return Err(format!("wall pair ({i}, {k}) for {n} particles and {nw} walls"));
    }
    let history = w.features.tangential || !nl.no_history;
    if w.features.tangential && nl.no_history {
        return Err("tangential forces without contact histories".into());
    }
    if history && (nl.shear.len() != nl.partner.len() || nl.wall_shear.len() != nl.wall_pairs.len()) {
        return Err(format!(
            "{} and {} contact histories for {} pairs and {} wall pairs",
            nl.shear.len(),
            nl.wall_shear.len(),
            nl.partner.len(),
            nl.wall_pairs.len()
        ));
    }
    if nl.wall_offset_build.len() != nw {
        return Err(format!("{} wall offsets for {nw} walls", nl.wall_offset_build.len()));
    }
    let cells = nl.ncell.iter().try_fold(1usize, |acc, &c| acc.checked_mul(c)).filter(|&c| c <= 4 * n + 64);
    match cells {
        Some(c) if nl.cell_start.len() == c + 1 => ordered_bounds("the cell list", &nl.cell_start, 0, n)?,
        _ if nl.cell_start.is_empty() && nl.ncell == [0; 3] => {}
        _ => return Err(format!("{} cell entries for a grid of {:?} cells", nl.cell_start.len(), nl.ncell)),
    }
    let b = &w.slabs.bounds;
    if !b.is_empty() && (b[0] != 0 || b[b.len() - 1] != n || b.windows(2).any(|x| x[0] > x[1])) {
        return Err(format!("slab bounds {:?} do not cover the {n} particles in order", &b[..b.len().min(8)]));
    }
    if nl.uniform && !p.uniform() {
        return Err("the neighbour list takes the particles as uniform, and they are not".into());
    }
    let features = w.scene_features();
    if w.features != features && w.features != crate::dem::forces::Features::GENERAL {
        return Err(format!("kernel features {:?} do not fit the scene ({features:?})", w.features));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn snapshot() -> Snapshot {
        let mut model = variables::new_model();
        model.params.scene = "impact".into();
        model.initialize(None).unwrap();
        Snapshot {
            model,
            state: State::StepComplete,
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            dirty: false,
            init_warnings: vec![],
            failure_cause: None,
        }
    }

    #[test]
    fn a_frame_round_trips_and_its_parts_are_where_the_layout_says() {
        let s = snapshot();
        let blob = encode(&s).unwrap();
        assert_eq!(&blob[..8], &MAGIC);
        assert_eq!(u32_at(&blob, 8), FORMAT_VERSION);
        assert_eq!(u64_at(&blob, 12), blob.len() as u64);
        assert_eq!(&blob[HEADER_LEN..HEADER_LEN + variables::GUID.len()], variables::GUID.as_bytes());
        let back = decode(&blob).unwrap();
        assert_eq!(back.model.sim.as_ref().unwrap().world, s.model.sim.as_ref().unwrap().world);
        assert_eq!(back.model.params, s.model.params);
    }

    #[test]
    fn every_malformed_frame_is_refused_with_its_cause() {
        let blob = encode(&snapshot()).unwrap();
        let cases: Vec<(Vec<u8>, &str)> = vec![
            (vec![], "empty"),
            (blob[..5].to_vec(), "truncated"),
            (blob[..blob.len() - 1].to_vec(), "truncated"),
            ([&blob[..], &[0]].concat(), "too long"),
            (b"PK\x03\x04 not a state at all".to_vec(), "magic"),
            (frame("{another-fmu}", FORMAT_VERSION, &blob[HEADER_LEN + variables::GUID.len()..blob.len() - 4]), "another FMU"),
            (frame(variables::GUID, FORMAT_VERSION + 1, b"x"), "format version"),
            (frame(variables::GUID, FORMAT_VERSION, b"\xff\xff"), "does not decode"),
        ];
        for (bad, needle) in cases {
            let e = decode(&bad).unwrap_err();
            assert!(e.contains(needle), "{needle}: {e}");
        }
        // Every single flipped bit, everywhere.
        for k in 0..blob.len() {
            let mut bad = blob.clone();
            bad[k] ^= 1 << (k % 8);
            assert!(decode(&bad).is_err(), "byte {k} flipped was accepted");
        }
    }

    #[test]
    fn a_frame_with_a_valid_checksum_and_broken_indices_is_refused() {
        let mut s = snapshot();
        let w = &mut s.model.sim.as_mut().unwrap().world;
        w.particles.material[0] = 7;
        let e = decode(&encode(&s).unwrap()).unwrap_err();
        assert!(e.contains("material"), "{e}");
        let mut s = snapshot();
        s.model.sim.as_mut().unwrap().world.particles.v.pop();
        let e = decode(&encode(&s).unwrap()).unwrap_err();
        assert!(e.contains("entries"), "{e}");
    }
}
