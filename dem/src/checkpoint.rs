//! Checkpoints: the complete state of a run in the middle of loading, so that a resumed run
//! continues bit for bit (the same neighbour list, contact history, grain order and ledger).
//!
//! Format: the magic `PSDCKPT2` (the format version), then length-prefixed little-endian
//! arrays (f64, u32, u8) in a fixed order written by [`Writer`] and read back by [`Reader`]; the
//! small protocol state is a JSON blob (floats round-trip exactly); last a CRC-32 of everything
//! before it, so a damaged file (one flipped bit) is refused instead of resuming to another
//! trace. Version 1 files (`PSDCKPT1`, no checksum, written before 2026-12-16) still read.

use crate::math::V3;
use std::io::{BufWriter, Write};

pub const MAGIC: &[u8; 8] = b"PSDCKPT2";
/// The version-1 magic (no checksum).
pub const MAGIC_V1: &[u8; 8] = b"PSDCKPT1";

/// Writes a checkpoint through to a sink (the file itself, or a `Vec`), its CRC-32 summed on
/// the way, so that a run never holds a second copy of its state in memory (base's is 50 MB,
/// and built in a `Vec` it took the resident set from 72 to 164 MB at each write). The first
/// write error is kept and returned by [`Writer::finish`]; the writes after it do nothing.
pub struct Writer<'a> {
    out: BufWriter<Summed<'a>>,
    error: Option<std::io::Error>,
}

/// The sink below the buffer, summing what reaches it (in the buffer's blocks, not 8 bytes at
/// a time).
struct Summed<'a> {
    out: &'a mut dyn Write,
    crc: crc32fast::Hasher,
}

impl Write for Summed<'_> {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        let n = self.out.write(b)?;
        self.crc.update(&b[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

impl<'a> Writer<'a> {
    pub fn new(out: &'a mut dyn Write) -> Writer<'a> {
        let summed = Summed {
            out,
            crc: crc32fast::Hasher::new(),
        };
        let mut w = Writer {
            out: BufWriter::with_capacity(1 << 16, summed),
            error: None,
        };
        w.put(MAGIC);
        w
    }
    fn put(&mut self, b: &[u8]) {
        if self.error.is_none() {
            if let Err(e) = self.out.write_all(b) {
                self.error = Some(e);
            }
        }
    }
    pub fn u64(&mut self, v: u64) {
        self.put(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.put(&v.to_le_bytes());
    }
    pub fn u8(&mut self, v: u8) {
        self.put(&[v]);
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
        v.iter().for_each(|x| self.put(&x.to_le_bytes()));
    }
    pub fn v3s(&mut self, v: &[V3]) {
        self.u64(v.len() as u64);
        v.iter().for_each(|x| self.v3(x));
    }
    pub fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.put(s.as_bytes());
    }
    /// The file finished: everything written through, then the CRC-32 of it all.
    pub fn finish(mut self) -> std::io::Result<()> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        let Summed { out, crc } = self.out.into_inner().map_err(|e| e.into_error())?;
        out.write_all(&crc.finalize().to_le_bytes())?;
        out.flush()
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Past the writer's 64 kB buffer (several flushes to the sink): the file ends in the CRC-32
    /// of everything before it, and reads back value for value.
    #[test]
    fn a_written_through_checkpoint_sums_and_reads_back() {
        let xs: Vec<f64> = (0..20_000).map(|k| k as f64 * 0.37 - 1e3).collect();
        let ids: Vec<u32> = (0..30_000).map(|k| k * 7).collect();
        let vs: Vec<V3> = (0..5_000).map(|k| V3::new(k as f64, -1.5, 1e-9)).collect();
        let mut bytes = Vec::new();
        let mut w = Writer::new(&mut bytes);
        w.str("scene");
        w.f64s(&xs);
        w.u32s(&ids);
        w.v3s(&vs);
        w.u8(7);
        w.finish().unwrap();
        assert!(bytes.len() > 3 * (1 << 16));
        let (body, tail) = bytes.split_at(bytes.len() - 4);
        assert_eq!(crc32fast::hash(body).to_le_bytes(), tail);
        let mut r = Reader::new(&bytes).unwrap();
        assert_eq!(r.str().unwrap(), "scene");
        assert_eq!(r.f64s().unwrap(), xs);
        assert_eq!(r.u32s().unwrap(), ids);
        assert_eq!(r.v3s().unwrap(), vs);
        assert_eq!(r.u8().unwrap(), 7);
        assert!(r.finished());
    }

    /// A sink that fails (a full disk) makes `finish` say so, however many writes came after.
    #[test]
    fn a_failing_sink_is_reported_by_finish() {
        struct Full(usize);
        impl Write for Full {
            fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
                if self.0 < b.len() {
                    return Err(std::io::Error::other("no space left"));
                }
                self.0 -= b.len();
                Ok(b.len())
            }
            fn flush(&mut self) -> std::io::Result<()> {
                Ok(())
            }
        }
        let mut sink = Full(100_000);
        let mut w = Writer::new(&mut sink);
        w.f64s(&vec![1.0; 50_000]);
        w.str("after");
        let e = w.finish().unwrap_err();
        assert!(e.to_string().contains("no space left"), "{e}");
    }
}
