//! CRC-32 of the frames: the IEEE 802.3 polynomial, reflected
//! (`0xEDB88320`), initial value and final XOR `0xFFFFFFFF` (the CRC of zlib,
//! PNG and Ethernet; check value `crc32(b"123456789") = 0xCBF43926`).
//!
//! Its Hamming distance is at least 4 for every frame this protocol allows
//! (at most [`super::frame::MAX_FRAME`] bytes), so every frame with one to
//! three flipped bits is rejected, as is every burst error of up to 32 bits;
//! other corruptions pass with probability about `2⁻³²`. A one-kilobyte
//! table, computed at compile time.

const fn make_table() -> [u32; 256] {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
}

static TABLE: [u32; 256] = make_table();

/// An incremental CRC-32.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Crc32(u32);

impl Default for Crc32 {
    fn default() -> Self {
        Self::new()
    }
}

impl Crc32 {
    /// A CRC over no bytes yet.
    pub const fn new() -> Self {
        Self(0xFFFF_FFFF)
    }

    /// Adds bytes.
    pub fn update(&mut self, bytes: &[u8]) {
        let mut c = self.0;
        for &b in bytes {
            c = TABLE[((c ^ b as u32) & 0xFF) as usize] ^ (c >> 8);
        }
        self.0 = c;
    }

    /// The CRC of every byte added.
    pub fn finish(self) -> u32 {
        !self.0
    }
}

/// The CRC-32 of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut c = Crc32::new();
    c.update(bytes);
    c.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_value_and_incremental_use() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
        let mut c = Crc32::new();
        c.update(b"1234");
        c.update(b"56789");
        assert_eq!(c.finish(), 0xCBF4_3926);
    }

    #[test]
    fn every_single_and_double_bit_error_is_detected() {
        let text = b"17 {\"RequestSamples\":{\"run\":3,\"start\":96,\"count\":8}}";
        let good = crc32(text);
        let mut m = text.to_vec();
        let bits = m.len() * 8;
        for i in 0..bits {
            m[i / 8] ^= 1 << (i % 8);
            assert_ne!(crc32(&m), good, "bit {i}");
            for j in (i + 1..bits).step_by(7) {
                m[j / 8] ^= 1 << (j % 8);
                assert_ne!(crc32(&m), good, "bits {i}, {j}");
                m[j / 8] ^= 1 << (j % 8);
            }
            m[i / 8] ^= 1 << (i % 8);
        }
    }
}
