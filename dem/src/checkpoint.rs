//! Checkpoints: the complete state of a run in the middle of loading, so that a resumed run
//! continues bit for bit (the same neighbour list, contact history, grain order and ledger).
//!
//! Format: the magic `PSDCKPT2` (the format version), then length-prefixed little-endian
//! arrays (f64, u32, u8) in a fixed order written by [`Writer`] and read back by [`Reader`]; the
//! small protocol state is a JSON blob (floats round-trip exactly); last a CRC-32 of everything
//! before it, so a damaged file (one flipped bit) is refused instead of resuming to another
//! trace. Version 1 files (`PSDCKPT1`, no checksum, written before 2026-12-16) still read.

use crate::math::V3;

pub const MAGIC: &[u8; 8] = b"PSDCKPT2";
/// The version-1 magic (no checksum).
pub const MAGIC_V1: &[u8; 8] = b"PSDCKPT1";

#[derive(Default)]
pub struct Writer {
    pub bytes: Vec<u8>,
}

impl Writer {
    pub fn new() -> Writer {
        let mut w = Writer::default();
        w.bytes.extend_from_slice(MAGIC);
        w
    }
    pub fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u8(&mut self, v: u8) {
        self.bytes.push(v);
    }
    pub fn v3(&mut self, v: &V3) {
        for k in 0..3 {
            self.f64(v[k]);
        }
    }
    pub fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        v.iter().for_each(|x| self.f64(*x));
    }
    pub fn u32s(&mut self, v: &[u32]) {
        self.u64(v.len() as u64);
        v.iter()
            .for_each(|x| self.bytes.extend_from_slice(&x.to_le_bytes()));
    }
    pub fn v3s(&mut self, v: &[V3]) {
        self.u64(v.len() as u64);
        v.iter().for_each(|x| self.v3(x));
    }
    pub fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.bytes.extend_from_slice(s.as_bytes());
    }
    /// The finished file: the bytes and their CRC-32.
    pub fn finish(mut self) -> Vec<u8> {
        let crc = crc32fast::hash(&self.bytes);
        self.bytes.extend_from_slice(&crc.to_le_bytes());
        self.bytes
    }
}

pub struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

pub type ReadResult<T> = Result<T, String>;

impl<'a> Reader<'a> {
    pub fn new(bytes: &'a [u8]) -> ReadResult<Reader<'a>> {
        if bytes.len() >= 8 && &bytes[..8] == MAGIC_V1 {
            return Ok(Reader { bytes, at: 8 });
        }
        if bytes.len() < 12 || &bytes[..8] != MAGIC {
            return Err("not a psd checkpoint (bad magic or format version)".into());
        }
        let (body, tail) = bytes.split_at(bytes.len() - 4);
        if crc32fast::hash(body).to_le_bytes() != tail {
            return Err(
                "the checkpoint is damaged (its CRC-32 does not match): run the scene again".into(),
            );
        }
        Ok(Reader { bytes: body, at: 8 })
    }
    fn take(&mut self, n: usize) -> ReadResult<&'a [u8]> {
        if self.at + n > self.bytes.len() {
            return Err("checkpoint is truncated".into());
        }
        let s = &self.bytes[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    pub fn u64(&mut self) -> ReadResult<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    pub fn f64(&mut self) -> ReadResult<f64> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    pub fn u8(&mut self) -> ReadResult<u8> {
        Ok(self.take(1)?[0])
    }
    pub fn v3(&mut self) -> ReadResult<V3> {
        Ok(V3::new(self.f64()?, self.f64()?, self.f64()?))
    }
    fn len(&mut self, item: usize) -> ReadResult<usize> {
        let n = self.u64()? as usize;
        if n.saturating_mul(item) > self.bytes.len() - self.at {
            return Err("checkpoint is truncated".into());
        }
        Ok(n)
    }
    pub fn f64s(&mut self) -> ReadResult<Vec<f64>> {
        let n = self.len(8)?;
        (0..n).map(|_| self.f64()).collect()
    }
    pub fn u32s(&mut self) -> ReadResult<Vec<u32>> {
        let n = self.len(4)?;
        (0..n)
            .map(|_| Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap())))
            .collect()
    }
    pub fn v3s(&mut self) -> ReadResult<Vec<V3>> {
        let n = self.len(24)?;
        (0..n).map(|_| self.v3()).collect()
    }
    pub fn str(&mut self) -> ReadResult<String> {
        let n = self.len(1)?;
        String::from_utf8(self.take(n)?.to_vec()).map_err(|_| "checkpoint: bad text".into())
    }
    pub fn finished(&self) -> bool {
        self.at == self.bytes.len()
    }
}
