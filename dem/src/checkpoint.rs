//! Checkpoints: the complete state of a run in the middle of loading, so that a resumed run
//! continues bit for bit (the same neighbour list, contact history, grain order and ledger).
//!
//! Format: the magic `PSDCKPT2` (the format version), then length-prefixed little-endian
//! arrays (f64, u32, u8) in a fixed order written by [`Writer`] and read back by [`Reader`]; the
//! small protocol state is a JSON blob (floats round-trip exactly); last a CRC-32 of everything
//! before it, so a damaged file (one flipped bit) is refused instead of resuming to another
//! trace. Version 1 files (`PSDCKPT1`, no checksum, written before 2026-12-16) still read.

use crate::math::V3;
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::Path;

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

/// A sink that sums what reaches it: below the writer's buffer (in the buffer's blocks, not 8
/// bytes at a time), and the reader's checksum pass (into `io::sink`).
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
        self.f64s_of(v.len(), v.iter().copied());
    }
    pub fn u32s(&mut self, v: &[u32]) {
        self.u32s_of(v.len(), v.iter().copied());
    }
    pub fn v3s(&mut self, v: &[V3]) {
        self.v3s_of(v.len(), v.iter().copied());
    }
    /// The array of the `n` values `values` yields, made as they are written (a state's
    /// derived arrays, such as each pair's shear spring, are not collected first).
    pub fn f64s_of(&mut self, n: usize, values: impl IntoIterator<Item = f64>) {
        self.array(n, values, |w, x| w.f64(x));
    }
    pub fn u32s_of(&mut self, n: usize, values: impl IntoIterator<Item = u32>) {
        self.array(n, values, |w, x| w.put(&x.to_le_bytes()));
    }
    pub fn v3s_of(&mut self, n: usize, values: impl IntoIterator<Item = V3>) {
        self.array(n, values, |w, x| w.v3(&x));
    }
    /// A length prefix `n` and the values; a count other than `n` would misread every array
    /// after it, so it fails the write.
    fn array<T>(
        &mut self,
        n: usize,
        values: impl IntoIterator<Item = T>,
        put: impl Fn(&mut Self, T),
    ) {
        self.u64(n as u64);
        let mut count = 0;
        for x in values {
            put(self, x);
            count += 1;
        }
        if count != n && self.error.is_none() {
            self.error = Some(std::io::Error::other(format!(
                "checkpoint writer: an array of {n} values had {count}"
            )));
        }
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

/// Reads a checkpoint back, from bytes in memory or from its file as it restores (a base
/// sample's is 50 MB: read whole, it sat beside the restored system and took a resumed run's
/// resident set to 127 MB). `Send`, so that a run opened on one thread resumes in a pool.
pub struct Reader<'a> {
    src: Box<dyn Read + Send + 'a>,
    /// Bytes of the body not read yet (the CRC-32 after it excluded).
    left: usize,
}

pub type ReadResult<T> = Result<T, String>;

const NOT_A_CHECKPOINT: &str = "not a psd checkpoint (bad magic or format version)";
const DAMAGED: &str = "the checkpoint is damaged (its CRC-32 does not match): run the scene again";
const TRUNCATED: &str = "checkpoint is truncated";

impl<'a> Reader<'a> {
    pub fn new(bytes: &'a [u8]) -> ReadResult<Reader<'a>> {
        Reader::from_source(std::io::Cursor::new(bytes), bytes.len() as u64, &|e| {
            format!("cannot read the checkpoint: {e}")
        })
    }

    /// The checkpoint file at `path`, read as the caller restores from it (nothing of it held
    /// whole in memory).
    pub fn open(path: &Path) -> ReadResult<Reader<'static>> {
        let fail = |e: std::io::Error| format!("cannot read {}: {e}", path.display());
        let file = File::open(path).map_err(fail)?;
        let len = file.metadata().map_err(fail)?.len();
        Reader::from_source(file, len, &fail)
    }

    /// A checkpoint of `len` bytes from `src`: the magic, and for version 2 the CRC-32 checked
    /// in a pass of its own before the reader is handed out, so that nothing is restored from
    /// a damaged file; then read through a 64 kB buffer.
    fn from_source<R: Read + Seek + Send + 'a>(
        mut src: R,
        len: u64,
        fail: &dyn Fn(std::io::Error) -> String,
    ) -> ReadResult<Reader<'a>> {
        let mut magic = [0u8; 8];
        if len < 8 {
            return Err(NOT_A_CHECKPOINT.into());
        }
        src.read_exact(&mut magic).map_err(fail)?;
        let body = if &magic == MAGIC_V1 {
            len - 8
        } else if len >= 12 && &magic == MAGIC {
            let mut summed = Summed {
                out: &mut std::io::sink(),
                crc: crc32fast::Hasher::new(),
            };
            summed.crc.update(&magic);
            let n = std::io::copy(&mut (&mut src).take(len - 12), &mut summed).map_err(fail)?;
            if n != len - 12 {
                return Err(TRUNCATED.into());
            }
            let mut tail = [0u8; 4];
            src.read_exact(&mut tail).map_err(fail)?;
            if summed.crc.finalize().to_le_bytes() != tail {
                return Err(DAMAGED.into());
            }
            src.seek(SeekFrom::Start(8)).map_err(fail)?;
            len - 12
        } else {
            return Err(NOT_A_CHECKPOINT.into());
        };
        let left = usize::try_from(body).map_err(|_| TRUNCATED.to_string())?;
        Ok(Reader {
            // `left` keeps every read inside the body, so the CRC after it is never returned
            src: Box::new(BufReader::with_capacity(1 << 16, src)),
            left,
        })
    }

    fn take<const N: usize>(&mut self) -> ReadResult<[u8; N]> {
        let mut b = [0u8; N];
        self.fill(&mut b)?;
        Ok(b)
    }
    fn fill(&mut self, b: &mut [u8]) -> ReadResult<()> {
        if b.len() > self.left {
            return Err(TRUNCATED.into());
        }
        self.src.read_exact(b).map_err(|e| match e.kind() {
            std::io::ErrorKind::UnexpectedEof => TRUNCATED.to_string(),
            _ => format!("cannot read the checkpoint: {e}"),
        })?;
        self.left -= b.len();
        Ok(())
    }
    pub fn u64(&mut self) -> ReadResult<u64> {
        Ok(u64::from_le_bytes(self.take()?))
    }
    pub fn f64(&mut self) -> ReadResult<f64> {
        Ok(f64::from_le_bytes(self.take()?))
    }
    pub fn u8(&mut self) -> ReadResult<u8> {
        Ok(self.take::<1>()?[0])
    }
    pub fn v3(&mut self) -> ReadResult<V3> {
        Ok(V3::new(self.f64()?, self.f64()?, self.f64()?))
    }
    fn len(&mut self, item: usize) -> ReadResult<usize> {
        let n = self.u64()? as usize;
        if n.saturating_mul(item) > self.left {
            return Err(TRUNCATED.into());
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
            .map(|_| Ok(u32::from_le_bytes(self.take()?)))
            .collect()
    }
    pub fn v3s(&mut self) -> ReadResult<Vec<V3>> {
        let n = self.len(24)?;
        (0..n).map(|_| self.v3()).collect()
    }
    pub fn str(&mut self) -> ReadResult<String> {
        let n = self.len(1)?;
        let mut b = vec![0u8; n];
        self.fill(&mut b)?;
        String::from_utf8(b).map_err(|_| "checkpoint: bad text".into())
    }
    pub fn finished(&self) -> bool {
        self.left == 0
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

    /// An array whose values do not match its length prefix fails the write.
    #[test]
    fn an_array_of_the_wrong_length_fails_the_write() {
        let mut bytes = Vec::new();
        let mut w = Writer::new(&mut bytes);
        w.f64s_of(3, [1.0, 2.0]);
        let e = w.finish().unwrap_err();
        assert!(e.to_string().contains("an array of 3 values had 2"), "{e}");
    }

    fn written(path: &Path) -> Vec<f64> {
        let xs: Vec<f64> = (0..40_000).map(|k| (k as f64).sqrt()).collect();
        let mut bytes = Vec::new();
        let mut w = Writer::new(&mut bytes);
        w.str("scene");
        w.f64s(&xs);
        w.finish().unwrap();
        std::fs::write(path, &bytes).unwrap();
        xs
    }

    /// A file reads back as its bytes do, the CRC-32 checked before the first value.
    #[test]
    fn a_checkpoint_file_reads_back_as_it_is_restored() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("checkpoint.bin");
        let xs = written(&path);
        let mut r = Reader::open(&path).unwrap();
        assert_eq!(r.str().unwrap(), "scene");
        assert_eq!(r.f64s().unwrap(), xs);
        assert!(r.finished());
        assert_eq!(r.u8().unwrap_err(), TRUNCATED);
    }

    /// One flipped bit, a cut-off tail, another file: each refused before anything is read.
    #[test]
    fn a_damaged_checkpoint_file_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("checkpoint.bin");
        written(&path);
        let good = std::fs::read(&path).unwrap();
        let mut flipped = good.clone();
        flipped[good.len() / 2] ^= 4;
        std::fs::write(&path, &flipped).unwrap();
        assert_eq!(Reader::open(&path).err().unwrap(), DAMAGED);
        std::fs::write(&path, &good[..good.len() - 100]).unwrap();
        assert_eq!(Reader::open(&path).err().unwrap(), DAMAGED);
        std::fs::write(&path, b"PSDCK").unwrap();
        assert_eq!(Reader::open(&path).err().unwrap(), NOT_A_CHECKPOINT);
        std::fs::write(&path, b"not a checkpoint at all").unwrap();
        assert_eq!(Reader::open(&path).err().unwrap(), NOT_A_CHECKPOINT);
        let missing = Reader::open(&dir.path().join("none.bin")).err().unwrap();
        assert!(
            missing.contains("cannot read") && missing.contains("none.bin"),
            "{missing}"
        );
    }

    /// A version-1 file (no checksum) still reads, from its file as from its bytes.
    #[test]
    fn a_version_1_checkpoint_file_still_reads() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("checkpoint.bin");
        let mut bytes = MAGIC_V1.to_vec();
        bytes.extend_from_slice(&3u64.to_le_bytes());
        bytes.extend_from_slice(b"old");
        std::fs::write(&path, &bytes).unwrap();
        assert_eq!(Reader::open(&path).unwrap().str().unwrap(), "old");
        assert_eq!(Reader::new(&bytes).unwrap().str().unwrap(), "old");
    }
}
