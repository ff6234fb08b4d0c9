//! Bounds-checked little-endian reading and writing of NatNet's packed C structures.

use crate::packet::DecodeError;

/// A cursor over a packet's payload: every read checks that its bytes are there and
/// fails with [`DecodeError::Truncated`] (naming what it was reading) when they are not.
#[derive(Debug, Clone)]
pub(crate) struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(data: &'a [u8]) -> Self {
        Self { data, pos: 0 }
    }

    /// Bytes read so far.
    pub(crate) fn pos(&self) -> usize {
        self.pos
    }

    /// Bytes left.
    pub(crate) fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    /// The next `n` bytes.
    pub(crate) fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], DecodeError> {
        if n > self.remaining() {
            return Err(DecodeError::Truncated {
                what,
                offset: self.pos,
                needed: n,
                available: self.remaining(),
            });
        }
        let bytes = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(bytes)
    }

    fn array<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], DecodeError> {
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N, what)?);
        Ok(out)
    }

    pub(crate) fn u8(&mut self, what: &'static str) -> Result<u8, DecodeError> {
        Ok(self.array::<1>(what)?[0])
    }
    pub(crate) fn u16(&mut self, what: &'static str) -> Result<u16, DecodeError> {
        Ok(u16::from_le_bytes(self.array(what)?))
    }
    pub(crate) fn i16(&mut self, what: &'static str) -> Result<i16, DecodeError> {
        Ok(i16::from_le_bytes(self.array(what)?))
    }
    pub(crate) fn i32(&mut self, what: &'static str) -> Result<i32, DecodeError> {
        Ok(i32::from_le_bytes(self.array(what)?))
    }
    pub(crate) fn u32(&mut self, what: &'static str) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }
    pub(crate) fn u64(&mut self, what: &'static str) -> Result<u64, DecodeError> {
        Ok(u64::from_le_bytes(self.array(what)?))
    }
    pub(crate) fn f64(&mut self, what: &'static str) -> Result<f64, DecodeError> {
        Ok(f64::from_le_bytes(self.array(what)?))
    }
    pub(crate) fn vec3(&mut self, what: &'static str) -> Result<[f32; 3], DecodeError> {
        let b = self.take(12, what)?;
        let f = |i: usize| f32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        Ok([f(0), f(4), f(8)])
    }

    /// Skips `n` bytes.
    pub(crate) fn skip(&mut self, n: usize, what: &'static str) -> Result<(), DecodeError> {
        self.take(n, what).map(|_| ())
    }

    /// A count (`i32`) of items of at least `min_size` bytes each: refused when negative or
    /// when that many items cannot fit in what is left (so a corrupt count never makes the
    /// decoder allocate or loop beyond the packet).
    pub(crate) fn count(
        &mut self,
        what: &'static str,
        min_size: usize,
    ) -> Result<usize, DecodeError> {
        let at = self.pos;
        let n = self.i32(what)?;
        let Ok(count) = usize::try_from(n) else {
            return Err(DecodeError::BadCount {
                what,
                offset: at,
                count: i64::from(n),
            });
        };
        if count.saturating_mul(min_size.max(1)) > self.remaining() {
            return Err(DecodeError::BadCount {
                what,
                offset: at,
                count: i64::from(n),
            });
        }
        Ok(count)
    }

    /// A NUL-terminated string (the NUL consumed, not returned); invalid UTF-8 is replaced.
    pub(crate) fn cstr(&mut self, what: &'static str) -> Result<String, DecodeError> {
        let rest = &self.data[self.pos..];
        let Some(end) = rest.iter().position(|b| *b == 0) else {
            return Err(DecodeError::Truncated {
                what,
                offset: self.pos,
                needed: rest.len() + 1,
                available: rest.len(),
            });
        };
        let s = String::from_utf8_lossy(&rest[..end]).into_owned();
        self.pos += end + 1;
        Ok(s)
    }

    /// Skips a NUL-terminated string.
    pub(crate) fn skip_cstr(&mut self, what: &'static str) -> Result<(), DecodeError> {
        let rest = &self.data[self.pos..];
        match rest.iter().position(|b| *b == 0) {
            Some(end) => {
                self.pos += end + 1;
                Ok(())
            }
            None => Err(DecodeError::Truncated {
                what,
                offset: self.pos,
                needed: rest.len() + 1,
                available: rest.len(),
            }),
        }
    }
}

/// A growing little-endian buffer (the encoders' side of [`Reader`]).
#[derive(Debug, Default, Clone)]
pub(crate) struct Writer {
    pub(crate) buf: Vec<u8>,
}

impl Writer {
    pub(crate) fn with_capacity(n: usize) -> Self {
        Self {
            buf: Vec::with_capacity(n),
        }
    }
    pub(crate) fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    pub(crate) fn u16(&mut self, v: u16) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn i16(&mut self, v: i16) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn i32(&mut self, v: i32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn f32(&mut self, v: f32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn vec3(&mut self, v: [f32; 3]) {
        v.into_iter().for_each(|x| self.f32(x));
    }
    /// A count as NatNet's `i32` (saturating: the encoders never hold 2³¹ items).
    pub(crate) fn count(&mut self, n: usize) {
        self.i32(i32::try_from(n).unwrap_or(i32::MAX));
    }
    pub(crate) fn cstr(&mut self, s: &str) {
        self.buf.extend(s.bytes().filter(|b| *b != 0));
        self.buf.push(0);
    }
    /// A fixed-size NUL-padded string field of `n` bytes (truncated to `n - 1`).
    pub(crate) fn fixed_str(&mut self, s: &str, n: usize) {
        let bytes: Vec<u8> = s.bytes().filter(|b| *b != 0).take(n - 1).collect();
        let pad = n - bytes.len();
        self.buf.extend_from_slice(&bytes);
        self.buf.extend(std::iter::repeat_n(0, pad));
    }
    /// Reserves an `i32` byte count to fill in with [`Writer::end_size`].
    pub(crate) fn begin_size(&mut self) -> usize {
        let at = self.buf.len();
        self.i32(0);
        at
    }
    /// Writes the bytes written since [`Writer::begin_size`] returned `at`.
    pub(crate) fn end_size(&mut self, at: usize) {
        let n = self.buf.len() - at - 4;
        let n = i32::try_from(n).unwrap_or(i32::MAX);
        self.buf[at..at + 4].copy_from_slice(&n.to_le_bytes());
    }
}
