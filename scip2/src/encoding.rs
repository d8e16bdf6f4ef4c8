//! Checksums and the 2/3/4-character encodings (scip2.md §1–§2).
//!
//! Every character carries 6 bits (`char − 0x30`); groups join big-endian.

/// The first character of the encoding alphabet (value 0).
pub const CHAR_OFFSET: u8 = 0x30;
/// The last character of the encoding alphabet (value 63).
pub const CHAR_MAX: u8 = 0x30 + 63;

/// A character is not in `0x30..=0x6F`, or a group has an unsupported width.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// A character outside the 6-bit alphabet.
    #[error("byte 0x{byte:02x} at offset {offset} is not a SCIP character (0x30..=0x6f)")]
    BadChar {
        /// The byte.
        byte: u8,
        /// Its offset in the group.
        offset: usize,
    },
    /// Only 1 to 4 characters make a value.
    #[error("a SCIP value has 1 to 4 characters, got {0}")]
    BadWidth(usize),
}

/// The checksum character of `payload`: `(Σ bytes & 0x3F) + 0x30` (scip2.md §1).
#[inline]
pub fn checksum(payload: &[u8]) -> u8 {
    let sum = payload.iter().fold(0u8, |acc, &b| acc.wrapping_add(b));
    (sum & 0x3F) + CHAR_OFFSET
}

/// True when the last byte of `line` is the checksum of the bytes before it.
pub fn checksum_ok(line: &[u8]) -> bool {
    match line.split_last() {
        Some((&sum, payload)) => checksum(payload) == sum,
        None => false,
    }
}

/// Decodes 1–4 characters into a value (big-endian 6-bit groups).
#[inline]
pub fn decode(chars: &[u8]) -> Result<u32, DecodeError> {
    if chars.is_empty() || chars.len() > 4 {
        return Err(DecodeError::BadWidth(chars.len()));
    }
    let mut value = 0u32;
    for (offset, &byte) in chars.iter().enumerate() {
        if !(CHAR_OFFSET..=CHAR_MAX).contains(&byte) {
            return Err(DecodeError::BadChar { byte, offset });
        }
        value = (value << 6) | u32::from(byte - CHAR_OFFSET);
    }
    Ok(value)
}

/// The largest value `width` characters can carry.
pub const fn max_value(width: usize) -> u32 {
    if width >= 5 {
        u32::MAX
    } else {
        (1u32 << (6 * width as u32)) - 1
    }
}

/// Encodes `value` into `width` (1–4) characters, appending them to `out`.
/// Values above [`max_value`] are saturated to it (the sensor cannot send more).
#[inline]
pub fn encode_into(value: u32, width: usize, out: &mut Vec<u8>) {
    let width = width.clamp(1, 4);
    let value = value.min(max_value(width));
    for i in (0..width).rev() {
        out.push(((value >> (6 * i)) & 0x3F) as u8 + CHAR_OFFSET);
    }
}

/// Encodes `value` into a fixed `N`-character array (saturating, as [`encode_into`]).
pub fn encode<const N: usize>(value: u32) -> [u8; N] {
    let mut out = [CHAR_OFFSET; N];
    let width = N.clamp(1, 4);
    let value = value.min(max_value(width));
    for (i, slot) in out.iter_mut().rev().take(width).enumerate() {
        *slot = ((value >> (6 * i)) & 0x3F) as u8 + CHAR_OFFSET;
    }
    out
}

/// The data encoding of a scan reply: GS/MS use 2 characters per value, GD/MD use 3.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Encoding {
    /// 2 characters, 12 bits (GS/MS), max 4095.
    Two,
    /// 3 characters, 18 bits (GD/MD), max 262 143.
    Three,
}

impl Encoding {
    /// Characters per value.
    pub const fn chars(self) -> usize {
        match self {
            Encoding::Two => 2,
            Encoding::Three => 3,
        }
    }

    /// Largest value.
    pub const fn max_value(self) -> u32 {
        max_value(self.chars())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn worked_examples_of_scip2_md() {
        assert_eq!(decode(b"CB"), Ok(1234));
        assert_eq!(decode(b"1Dh"), Ok(5432));
        assert_eq!(decode(b"m2@0"), Ok(16_000_000));
        assert_eq!(encode::<3>(5432), *b"1Dh");
        assert_eq!(encode::<4>(1_234_567), *b"4]J7");
        assert_eq!(checksum(b"00"), b'P');
        assert_eq!(checksum(b"99"), b'b');
        assert_eq!(checksum(b"ARES:1024"), b'\\');
        assert!(checksum_ok(b"ZR3h7"));
        assert_eq!(decode(b"ZR3h"), Ok(11_149_560));
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        assert_eq!(decode(b""), Err(DecodeError::BadWidth(0)));
        assert_eq!(decode(b"00000"), Err(DecodeError::BadWidth(5)));
        assert_eq!(decode(b"0/"), Err(DecodeError::BadChar { byte: b'/', offset: 1 }));
        assert_eq!(decode(b"p"), Err(DecodeError::BadChar { byte: b'p', offset: 0 }));
        assert!(!checksum_ok(b""));
    }

    #[test]
    fn encoding_saturates() {
        let mut out = Vec::new();
        encode_into(5000, 2, &mut out);
        assert_eq!(decode(&out), Ok(4095));
    }
}
