//! The one byte codec of the crate's saved states: little-endian fixed-width integers and
//! IEEE bit patterns, an FNV-1a 64 checksum. The core's [`Snapshot`](super::Snapshot) and the
//! FMU's saved state (`fmi2::state`) are both written and read with it.

#![forbid(unsafe_code)]

/// FNV-1a 64 of `bytes`.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Appends values to a byte vector.
#[derive(Clone, Debug, Default)]
pub struct Writer(pub Vec<u8>);

impl Writer {
    /// An empty writer with room for `n` bytes.
    pub fn with_capacity(n: usize) -> Writer {
        Writer(Vec::with_capacity(n))
    }
    /// Raw bytes.
    pub fn bytes(&mut self, b: &[u8]) {
        self.0.extend_from_slice(b);
    }
    /// One byte.
    pub fn u8(&mut self, x: u8) {
        self.0.push(x);
    }
    /// A u32.
    pub fn u32(&mut self, x: u32) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    /// A u64.
    pub fn u64(&mut self, x: u64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    /// An f64 by its bits.
    pub fn f64(&mut self, x: f64) {
        self.u64(x.to_bits());
    }
    /// Several f64.
    pub fn f64s(&mut self, xs: &[f64]) {
        for &x in xs {
            self.f64(x);
        }
    }
    /// Appends the checksum of everything written and returns the bytes.
    pub fn seal(mut self) -> Vec<u8> {
        let sum = fnv1a(&self.0);
        self.u64(sum);
        self.0
    }
}

/// Reads values from a byte slice; every read checks the length.
#[derive(Clone, Debug)]
pub struct Reader<'a> {
    b: &'a [u8],
    /// Position of the next read.
    pub pos: usize,
}

impl<'a> Reader<'a> {
    /// Reads `b` from `pos`.
    pub fn new(b: &'a [u8], pos: usize) -> Reader<'a> {
        Reader { b, pos }
    }
    /// Bytes left.
    pub fn left(&self) -> usize {
        self.b.len().saturating_sub(self.pos)
    }
    /// The next `n` bytes.
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.b.len())
            .ok_or("truncated")?;
        let s = &self.b[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    /// One byte.
    pub fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take(1)?[0])
    }
    /// A u32.
    pub fn u32(&mut self) -> Result<u32, String> {
        let mut a = [0u8; 4];
        a.copy_from_slice(self.take(4)?);
        Ok(u32::from_le_bytes(a))
    }
    /// A u64.
    pub fn u64(&mut self) -> Result<u64, String> {
        let mut a = [0u8; 8];
        a.copy_from_slice(self.take(8)?);
        Ok(u64::from_le_bytes(a))
    }
    /// An f64 by its bits.
    pub fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_bits(self.u64()?))
    }
    /// A finite f64, or an error naming `what`.
    pub fn finite(&mut self, what: &str) -> Result<f64, String> {
        let x = self.f64()?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(format!("{what} is not finite"))
        }
    }
    /// `n` f64 (the length checked first, so that a huge `n` allocates nothing).
    pub fn f64s(&mut self, n: usize) -> Result<Vec<f64>, String> {
        if n.checked_mul(8).map_or(true, |b| b > self.left()) {
            return Err("truncated".into());
        }
        (0..n).map(|_| self.f64()).collect()
    }
}

/// Splits a sealed blob into its body and checks the checksum at its end.
pub fn unseal(bytes: &[u8]) -> Result<&[u8], String> {
    if bytes.len() < 8 {
        return Err("truncated".into());
    }
    let (body, tail) = bytes.split_at(bytes.len() - 8);
    let mut t = [0u8; 8];
    t.copy_from_slice(tail);
    if fnv1a(body) != u64::from_le_bytes(t) {
        return Err("checksum mismatch (corrupted or truncated)".into());
    }
    Ok(body)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_round_trip_and_damage_is_detected() {
        let mut w = Writer::default();
        w.bytes(b"AB");
        w.u8(7);
        w.u32(0xdead_beef);
        w.f64s(&[1.5, -0.0, f64::MAX]);
        let sealed = w.seal();
        let body = unseal(&sealed).unwrap();
        let mut r = Reader::new(body, 2);
        assert_eq!(r.u8().unwrap(), 7);
        assert_eq!(r.u32().unwrap(), 0xdead_beef);
        let xs = r.f64s(3).unwrap();
        assert_eq!(xs[1].to_bits(), (-0.0f64).to_bits());
        assert!(r.f64().is_err() && r.f64s(usize::MAX).is_err());
        for k in 0..sealed.len() {
            let mut bad = sealed.clone();
            bad[k] ^= 1;
            assert!(unseal(&bad).is_err(), "byte {k}");
        }
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
    }
}
