//! Framing: one message per line, `<seq> <crc> <json>\n`.
//!
//! - `seq`: the sequence number, decimal `u32`, `0` or without leading
//!   zeros, at most 10 digits;
//! - `crc`: exactly eight lowercase hexadecimal digits, the
//!   [CRC-32](super::crc) of the bytes `<seq> <json>` (the line without the
//!   CRC field and its space), so a corrupted sequence number is caught too;
//! - `json`: the message, non-empty;
//! - every byte of a line is printable ASCII (`0x20..=0x7E`), and a line
//!   holds at most [`MAX_FRAME`] bytes before its `\n`.
//!
//! The [`Decoder`] takes bytes one at a time and never panics, whatever it
//! is fed. A line is judged whole when its `\n` arrives: any defect rejects
//! that line only, and decoding resumes with the next byte after the `\n`
//! (resynchronisation). A line that outgrows the buffer is reported once
//! ([`WireError::TooLong`]) and skipped up to its `\n`. Empty lines are
//! ignored, so a sender can flush a peer's partial line by sending `\n`.

use super::crc::Crc32;

/// Longest line (bytes before the `\n`) either side sends or accepts.
pub const MAX_FRAME: usize = 2048;

/// Why a line or message was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum WireError {
    /// The line is longer than the decoder's buffer (or than
    /// [`MAX_FRAME`] when encoding).
    TooLong,
    /// A byte outside printable ASCII.
    NotAscii,
    /// The `<seq> <crc> ` header is malformed.
    Header {
        /// What is wrong with it.
        reason: &'static str,
    },
    /// The CRC does not match.
    BadCrc,
    /// The JSON nests deeper than any message of the protocol.
    TooDeep,
    /// The JSON is not a message of the protocol (or, encoding, does not
    /// fit the buffer).
    Json,
    /// Bytes follow the JSON value.
    TrailingData,
    /// A number is NaN or infinite (serde-json-core reads `null` as NaN and
    /// `1e999` as infinity; it writes NaN as `null`).
    NonFinite,
    /// The output buffer is too small.
    BufferTooSmall,
}

impl core::fmt::Display for WireError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            WireError::TooLong => write!(f, "frame longer than {MAX_FRAME} bytes"),
            WireError::NotAscii => write!(f, "byte outside printable ASCII"),
            WireError::Header { reason } => write!(f, "bad frame header: {reason}"),
            WireError::BadCrc => write!(f, "CRC mismatch"),
            WireError::TooDeep => write!(f, "JSON nested too deeply"),
            WireError::Json => write!(f, "not a protocol message"),
            WireError::TrailingData => write!(f, "bytes after the message"),
            WireError::NonFinite => write!(f, "non-finite number"),
            WireError::BufferTooSmall => write!(f, "output buffer too small"),
        }
    }
}

impl core::error::Error for WireError {}

/// A line that passed the frame checks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Frame<'a> {
    /// Its sequence number.
    pub seq: u32,
    /// The JSON bytes.
    pub payload: &'a [u8],
    /// The whole line, without the `\n`.
    pub line: &'a [u8],
}

fn header(reason: &'static str) -> WireError {
    WireError::Header { reason }
}

fn hex_value(b: u8) -> Option<u32> {
    match b {
        b'0'..=b'9' => Some((b - b'0') as u32),
        b'a'..=b'f' => Some((b - b'a' + 10) as u32),
        _ => None,
    }
}

/// Checks one line (without its `\n`).
pub fn parse_line(line: &[u8]) -> Result<Frame<'_>, WireError> {
    if line.len() > MAX_FRAME {
        return Err(WireError::TooLong);
    }
    if line.iter().any(|&b| !(0x20..=0x7E).contains(&b)) {
        return Err(WireError::NotAscii);
    }
    let digits = line
        .iter()
        .position(|&b| b == b' ')
        .ok_or(header("no space after the sequence number"))?;
    let seq_text = &line[..digits];
    if seq_text.is_empty() || seq_text.len() > 10 {
        return Err(header("sequence number must have 1 to 10 digits"));
    }
    if seq_text.len() > 1 && seq_text[0] == b'0' {
        return Err(header("sequence number with a leading zero"));
    }
    let mut seq: u64 = 0;
    for &b in seq_text {
        if !b.is_ascii_digit() {
            return Err(header("sequence number is not decimal"));
        }
        seq = seq * 10 + (b - b'0') as u64;
    }
    let seq = u32::try_from(seq).map_err(|_| header("sequence number exceeds u32"))?;
    let rest = &line[digits + 1..];
    if rest.len() < 10 || rest[8] != b' ' {
        return Err(header("CRC must be 8 hex digits and a space"));
    }
    let mut crc = 0u32;
    for &b in &rest[..8] {
        crc = (crc << 4) | hex_value(b).ok_or(header("CRC is not lowercase hex"))?;
    }
    let payload = &rest[9..];
    let mut c = Crc32::new();
    c.update(seq_text);
    c.update(b" ");
    c.update(payload);
    if c.finish() != crc {
        return Err(WireError::BadCrc);
    }
    Ok(Frame { seq, payload, line })
}

/// A streaming line decoder with a buffer of `L` bytes (use
/// [`MAX_FRAME`]).
#[derive(Clone, Debug)]
pub struct Decoder<const L: usize> {
    buf: heapless::Vec<u8, L>,
    /// Skipping the rest of a line that did not fit.
    discarding: bool,
    /// The buffer holds the line last returned: clear it first.
    stale: bool,
}

impl<const L: usize> Default for Decoder<L> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const L: usize> Decoder<L> {
    /// An empty decoder.
    pub const fn new() -> Self {
        Self {
            buf: heapless::Vec::new(),
            discarding: false,
            stale: false,
        }
    }

    /// Forgets any partial line (after a reconnection).
    pub fn reset(&mut self) {
        self.buf.clear();
        self.discarding = false;
        self.stale = false;
    }

    /// Takes one byte. Returns a result when a line ends (or overflows):
    /// the frame, borrowed until the next call, or why the line was
    /// refused.
    pub fn push(&mut self, byte: u8) -> Option<Result<Frame<'_>, WireError>> {
        if self.stale {
            self.buf.clear();
            self.stale = false;
        }
        if byte == b'\n' {
            if self.discarding {
                self.discarding = false;
                return None;
            }
            if self.buf.is_empty() {
                return None;
            }
            self.stale = true;
            return Some(parse_line(&self.buf));
        }
        if self.discarding {
            return None;
        }
        if self.buf.push(byte).is_err() {
            self.buf.clear();
            self.discarding = true;
            return Some(Err(WireError::TooLong));
        }
        None
    }
}

/// Writes the frame `<seq> <crc> <json>\n` of `message` into `out`;
/// returns its length (the `\n` included). Refuses a message with a
/// non-finite number (it would travel as `null`) and a line longer than
/// [`MAX_FRAME`].
pub fn encode<T: serde::Serialize + ?Sized>(
    seq: u32,
    message: &T,
    finite: bool,
    out: &mut [u8],
) -> Result<usize, WireError> {
    if !finite {
        return Err(WireError::NonFinite);
    }
    let mut digits = [0u8; 10];
    let mut n = 0;
    let mut v = seq;
    loop {
        digits[n] = b'0' + (v % 10) as u8;
        n += 1;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    digits[..n].reverse();
    let head = n + 1 + 8 + 1;
    if out.len() < head + 2 {
        return Err(WireError::BufferTooSmall);
    }
    let end = out.len() - 1; // room for the '\n'
    let json = serde_json_core::to_slice(message, &mut out[head..end]).map_err(|e| match e {
        serde_json_core::ser::Error::BufferFull => WireError::BufferTooSmall,
        _ => WireError::Json,
    })?;
    let len = head + json;
    if len > MAX_FRAME {
        return Err(WireError::TooLong);
    }
    out[..n].copy_from_slice(&digits[..n]);
    out[n] = b' ';
    let mut c = Crc32::new();
    c.update(&digits[..n]);
    c.update(b" ");
    c.update(&out[head..len]);
    let crc = c.finish();
    for (i, slot) in out[n + 1..n + 9].iter_mut().enumerate() {
        let nibble = (crc >> (28 - 4 * i)) & 0xF;
        *slot = b"0123456789abcdef"[nibble as usize];
    }
    out[n + 9] = b' ';
    out[len] = b'\n';
    Ok(len + 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn line(seq: u32, json: &str) -> std::vec::Vec<u8> {
        let mut c = Crc32::new();
        let s = std::format!("{seq}");
        c.update(s.as_bytes());
        c.update(b" ");
        c.update(json.as_bytes());
        std::format!("{seq} {:08x} {json}\n", c.finish()).into_bytes()
    }

    fn feed<const L: usize>(
        d: &mut Decoder<L>,
        bytes: &[u8],
    ) -> std::vec::Vec<Result<(u32, std::vec::Vec<u8>), WireError>> {
        let mut out = std::vec::Vec::new();
        for &b in bytes {
            if let Some(r) = d.push(b) {
                out.push(r.map(|f| (f.seq, f.payload.to_vec())));
            }
        }
        out
    }

    #[test]
    fn encode_then_decode() {
        let mut buf = [0u8; 64];
        let n = encode(42, &(1u8, 2.5f64), true, &mut buf).unwrap();
        assert_eq!(&buf[..n], line(42, "[1,2.5]").as_slice());
        let mut d = Decoder::<MAX_FRAME>::new();
        assert_eq!(feed(&mut d, &buf[..n]), [Ok((42, b"[1,2.5]".to_vec()))]);
        assert_eq!(
            encode(1, &1.0f64, false, &mut buf),
            Err(WireError::NonFinite)
        );
        assert_eq!(
            encode(1, &[1.0f64; 8], true, &mut buf[..20]),
            Err(WireError::BufferTooSmall)
        );
        let n = encode(u32::MAX, &0u8, true, &mut buf).unwrap();
        assert_eq!(parse_line(&buf[..n - 1]).unwrap().seq, u32::MAX);
    }

    #[test]
    fn header_defects_are_refused() {
        let good = line(7, "{}");
        assert!(parse_line(&good[..good.len() - 1]).is_ok());
        let cases: [&[u8]; 9] = [
            b"",
            b"7",
            b"07 00000000 {}",
            b"x 00000000 {}",
            b"4294967296 00000000 {}",
            b"12345678901 00000000 {}",
            b"7 0000000 {}",
            b"7 0000000g {}",
            b"7 00000000 ",
        ];
        for c in cases {
            assert!(
                matches!(parse_line(c), Err(WireError::Header { .. })),
                "{:?}",
                core::str::from_utf8(c)
            );
        }
        // Uppercase hex is not the canonical form.
        let upper = std::string::String::from_utf8(good.clone())
            .unwrap()
            .to_uppercase();
        assert!(parse_line(&upper.as_bytes()[..upper.len() - 1]).is_err());
        let mut bad = good.clone();
        bad[0] = b'8';
        assert_eq!(parse_line(&bad[..bad.len() - 1]), Err(WireError::BadCrc));
        assert_eq!(parse_line(b"7 00000000 \x01"), Err(WireError::NotAscii));
    }

    #[test]
    fn resynchronises_after_garbage_and_overflow() {
        let mut d = Decoder::<32>::new();
        let mut stream = b"garbage\n\n\n".to_vec();
        stream.extend(line(1, "[1]"));
        stream.extend([b'x'; 100]);
        stream.push(b'\n');
        stream.extend(line(2, "[2]"));
        stream.extend(b"no newline yet");
        let got = feed(&mut d, &stream);
        assert_eq!(got.len(), 4, "{got:?}");
        assert!(matches!(got[0], Err(WireError::Header { .. })));
        assert_eq!(got[1], Ok((1, b"[1]".to_vec())));
        assert_eq!(got[2], Err(WireError::TooLong));
        assert_eq!(got[3], Ok((2, b"[2]".to_vec())));
        d.reset();
        assert_eq!(feed(&mut d, &line(3, "[3]")), [Ok((3, b"[3]".to_vec()))]);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        #[test]
        fn never_panics_on_random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..4000)) {
            let mut d = Decoder::<MAX_FRAME>::new();
            for r in feed(&mut d, &bytes).into_iter().flatten() {
                // A random line passing the CRC is possible but rare; it
                // must at least be well-formed.
                prop_assert!(!r.1.is_empty());
            }
        }

        #[test]
        fn a_mutated_frame_is_never_accepted_altered(
            seq in any::<u32>(),
            payload in "[ -~]{1,200}",
            flips in proptest::collection::vec((any::<usize>(), 0u8..8), 1..4),
        ) {
            let good = line(seq, &payload);
            let mut bad = good.clone();
            let body = good.len() - 1; // keep the '\n'
            for (at, bit) in &flips {
                bad[at % body] ^= 1 << bit;
            }
            let mut d = Decoder::<MAX_FRAME>::new();
            for r in feed(&mut d, &bad).into_iter().flatten() {
                // Up to three flipped bits: CRC-32 catches all of them,
                // unless the flips cancel out.
                prop_assert_eq!(&r, &(seq, payload.as_bytes().to_vec()));
                prop_assert_eq!(&bad, &good);
            }
        }
    }
}
