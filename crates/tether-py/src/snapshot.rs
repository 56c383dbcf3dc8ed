//! The Python snapshot format: the core's snapshot wrapped with what only the
//! binding knows (the default `dt`, the Python ids of bodies and constraints,
//! and which bodies each constraint joins, by id).
//!
//! Layout, little endian: magic `TETHERPY`, format version (u32), FNV-1a 64
//! checksum (u64) of every byte after it, dt (f32 bits),
//! next body id (u64), next constraint id (u64), body count (u32) and one id per
//! body in the core's body order, constraint count (u32) and per constraint in
//! the core's joint order its id, body A's id (`u64::MAX` for the world) and
//! body B's id, then (version 3) the bodies removed since the last step
//! whose end events the next step reports: their count (u32) and per body
//! its slot index and generation (u32 each) and id (u64), then the core
//! snapshot's length (u64) and bytes (which carry their own header and
//! checksum). Version 2 is read too (without removed bodies). Version 1 had
//! no checksum: a changed id went unnoticed.

const MAGIC: &[u8; 8] = b"TETHERPY";
const VERSION: u32 = 3;
/// The oldest version still read.
const OLDEST: u32 = 2;
/// Where the checksummed part starts: after magic, version and checksum.
const BODY_START: usize = 8 + 4 + 8;

/// FNV-1a, 64 bits (the core's snapshot checksum, too).
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        hash ^= u64::from(b);
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    hash
}
/// Body A of a constraint anchored to the world.
pub const NO_BODY: u64 = u64::MAX;

/// A constraint as the binding records it: its id and the ids of its bodies.
#[derive(Clone, Debug, PartialEq)]
pub struct ConstraintIds {
    pub id: u64,
    pub body_a: Option<u64>,
    pub body_b: u64,
}

/// Everything the Python snapshot holds besides the core's bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    pub dt: f32,
    pub next_body_id: u64,
    pub next_constraint_id: u64,
    /// Body ids, in the core's body order.
    pub bodies: Vec<u64>,
    /// Constraints, in the core's joint order.
    pub constraints: Vec<ConstraintIds>,
    /// Bodies removed since the last step: (slot index, generation, id),
    /// sorted.
    pub removed: Vec<(u32, u32, u64)>,
}

/// Wraps a core snapshot with the header.
pub fn encode(header: &Header, core: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(48 + 8 * header.bodies.len() + 24 * header.constraints.len() + core.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&0u64.to_le_bytes()); // the checksum, below
    out.extend_from_slice(&header.dt.to_bits().to_le_bytes());
    out.extend_from_slice(&header.next_body_id.to_le_bytes());
    out.extend_from_slice(&header.next_constraint_id.to_le_bytes());
    out.extend_from_slice(&(header.bodies.len() as u32).to_le_bytes());
    for id in &header.bodies {
        out.extend_from_slice(&id.to_le_bytes());
    }
    out.extend_from_slice(&(header.constraints.len() as u32).to_le_bytes());
    for c in &header.constraints {
        out.extend_from_slice(&c.id.to_le_bytes());
        out.extend_from_slice(&c.body_a.unwrap_or(NO_BODY).to_le_bytes());
        out.extend_from_slice(&c.body_b.to_le_bytes());
    }
    out.extend_from_slice(&(header.removed.len() as u32).to_le_bytes());
    for &(index, generation, id) in &header.removed {
        out.extend_from_slice(&index.to_le_bytes());
        out.extend_from_slice(&generation.to_le_bytes());
        out.extend_from_slice(&id.to_le_bytes());
    }
    out.extend_from_slice(&(core.len() as u64).to_le_bytes());
    out.extend_from_slice(core);
    let sum = fnv1a(&out[BODY_START..]);
    out[12..BODY_START].copy_from_slice(&sum.to_le_bytes());
    out
}

struct Reader<'a>(&'a [u8]);

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        if self.0.len() < n {
            return Err("truncated".into());
        }
        let (head, rest) = self.0.split_at(n);
        self.0 = rest;
        Ok(head)
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().expect("4 bytes")))
    }
    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes")))
    }
    /// A count of items of `size` bytes each, refused if the rest is too short
    /// to hold them (so a corrupt count cannot make us allocate wildly).
    fn count(&mut self, size: usize) -> Result<usize, String> {
        let n = self.u32()? as usize;
        if n.saturating_mul(size) > self.0.len() {
            return Err("truncated".into());
        }
        Ok(n)
    }
}

/// Splits a Python snapshot into its header and the core's bytes. The header
/// is checked for internal consistency; matching it against the restored core
/// world is the caller's job.
pub fn decode(blob: &[u8]) -> Result<(Header, &[u8]), String> {
    let mut r = Reader(blob);
    if r.take(MAGIC.len()).map_err(|_| "too short")? != MAGIC {
        return Err("it does not start with the tether Python snapshot magic".into());
    }
    let version = r.u32()?;
    if version > VERSION {
        return Err(format!("format version {version} was written by a newer tether; this one reads version {VERSION}"));
    }
    if version < OLDEST {
        return Err(format!("format version {version} is not readable; this tether reads versions {OLDEST} to {VERSION}"));
    }
    let sum = r.u64()?;
    if fnv1a(r.0) != sum {
        return Err("checksum mismatch: the bytes were changed after the snapshot was taken".into());
    }
    let dt = f32::from_bits(r.u32()?);
    if !(dt.is_finite() && dt > 0.0) {
        return Err(format!("dt {dt} is not a positive number"));
    }
    let next_body_id = r.u64()?;
    let next_constraint_id = r.u64()?;
    let n = r.count(8)?;
    let bodies = (0..n).map(|_| r.u64()).collect::<Result<Vec<_>, _>>()?;
    let n = r.count(24)?;
    let mut constraints = Vec::with_capacity(n);
    for _ in 0..n {
        let id = r.u64()?;
        let a = r.u64()?;
        let body_b = r.u64()?;
        constraints.push(ConstraintIds { id, body_a: (a != NO_BODY).then_some(a), body_b });
    }
    let mut removed = Vec::new();
    if version >= 3 {
        let n = r.count(16)?;
        for _ in 0..n {
            removed.push((r.u32()?, r.u32()?, r.u64()?));
        }
    }
    let core_len = r.u64()?;
    if core_len != r.0.len() as u64 {
        return Err(format!("the core snapshot should be {core_len} bytes, {} remain", r.0.len()));
    }
    let header = Header { dt, next_body_id, next_constraint_id, bodies, constraints, removed };
    check(&header)?;
    Ok((header, r.0))
}

fn check(h: &Header) -> Result<(), String> {
    let mut seen = std::collections::HashSet::new();
    for &id in &h.bodies {
        if id >= h.next_body_id || !seen.insert(id) {
            return Err(format!("body id {id} is repeated or not below the next id"));
        }
    }
    let mut seen_c = std::collections::HashSet::new();
    for c in &h.constraints {
        if c.id >= h.next_constraint_id || !seen_c.insert(c.id) {
            return Err(format!("constraint id {} is repeated or not below the next id", c.id));
        }
        if c.body_a.is_some_and(|a| !seen.contains(&a)) || !seen.contains(&c.body_b) {
            return Err(format!("constraint {} joins a body that is not in the snapshot", c.id));
        }
    }
    let mut last = None;
    for &(index, generation, id) in &h.removed {
        if id >= h.next_body_id || !seen.insert(id) {
            return Err(format!("removed body id {id} is repeated, live or not below the next id"));
        }
        if last.is_some_and(|l| l >= (index, generation)) {
            return Err("removed bodies are not in order".into());
        }
        last = Some((index, generation));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> Header {
        Header {
            dt: 1.0 / 60.0,
            next_body_id: 5,
            next_constraint_id: 2,
            bodies: vec![0, 2, 4],
            constraints: vec![
                ConstraintIds { id: 0, body_a: None, body_b: 2 },
                ConstraintIds { id: 1, body_a: Some(0), body_b: 4 },
            ],
            removed: vec![(1, 0, 1), (3, 2, 3)],
        }
    }

    #[test]
    fn round_trips() {
        let blob = encode(&header(), b"core bytes");
        let (h, core) = decode(&blob).unwrap();
        assert_eq!(h, header());
        assert_eq!(core, b"core bytes");
    }

    #[test]
    fn every_truncation_and_extension_is_refused() {
        let blob = encode(&header(), b"core bytes");
        for n in 0..blob.len() {
            assert!(decode(&blob[..n]).is_err(), "accepted a blob cut to {n} bytes");
        }
        let mut longer = blob.clone();
        longer.push(0);
        assert!(decode(&longer).is_err());
    }

    #[test]
    fn inconsistent_headers_are_refused() {
        let mut h = header();
        h.bodies.push(2);
        assert!(decode(&encode(&h, b"")).unwrap_err().contains("repeated"));
        let mut h = header();
        h.constraints[1].body_b = 3;
        assert!(decode(&encode(&h, b"")).unwrap_err().contains("not in the snapshot"));
        let mut h = header();
        h.dt = 0.0;
        assert!(decode(&encode(&h, b"")).is_err());
        let mut blob = encode(&header(), b"");
        blob[0] = b'X';
        assert!(decode(&blob).unwrap_err().contains("magic"));
    }

    #[test]
    fn a_huge_count_is_refused_without_allocating() {
        let mut blob = encode(&Header { bodies: vec![], constraints: vec![], removed: vec![], ..header() }, b"");
        // The body count sits after magic, version, checksum, dt and the two next ids.
        let at = BODY_START + 4 + 8 + 8;
        blob[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        let sum = fnv1a(&blob[BODY_START..]);
        blob[12..BODY_START].copy_from_slice(&sum.to_le_bytes());
        assert_eq!(decode(&blob).unwrap_err(), "truncated");
    }

    #[test]
    fn version_2_without_removed_bodies_is_read() {
        let h = Header { removed: vec![], ..header() };
        let v3 = encode(&h, b"core bytes");
        // Version 2: no removed-body list (its count sits before the core length).
        let count_at = v3.len() - b"core bytes".len() - 8 - 4;
        let mut v2 = v3[..count_at].to_vec();
        v2.extend_from_slice(&v3[count_at + 4..]);
        v2[8..12].copy_from_slice(&2u32.to_le_bytes());
        let sum = fnv1a(&v2[BODY_START..]);
        v2[12..BODY_START].copy_from_slice(&sum.to_le_bytes());
        let (read, core) = decode(&v2).unwrap();
        assert_eq!((read, core), (h, &b"core bytes"[..]));
    }

    #[test]
    fn every_byte_change_and_other_versions_are_refused() {
        let blob = encode(&header(), b"core bytes");
        for at in 0..blob.len() {
            let mut bad = blob.clone();
            bad[at] ^= 0x10;
            assert!(decode(&bad).is_err(), "a change of byte {at} was accepted");
        }
        let mut future = blob.clone();
        future[8..12].copy_from_slice(&4u32.to_le_bytes());
        assert!(decode(&future).unwrap_err().contains("newer tether"));
    }
}
