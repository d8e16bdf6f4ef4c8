//! Netpbm greymaps: binary P5 and ASCII P2, 8-bit, with `#` comments in the header.
//! Small enough to own, and owning it lets every error name the byte offset or pixel at fault.

use std::path::Path;

use super::MapError;

/// A decoded greymap; `pixels` are row-major from the *top* row, as in the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pgm {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// The header's maximum value (1…255).
    pub max_value: u16,
    /// `width × height` values.
    pub pixels: Vec<u8>,
}

/// Reads a P5 or P2 file.
pub fn read_pgm(path: &Path) -> Result<Pgm, MapError> {
    let bytes = std::fs::read(path).map_err(|e| MapError::new(path, format!("cannot read: {e}")))?;
    parse_pgm(&bytes).map_err(|reason| MapError::new(path, reason))
}

/// Writes a binary P5 file with max value 255.
pub fn write_pgm(path: &Path, pgm: &Pgm) -> Result<(), MapError> {
    let mut out = format!("P5\n# written by shared-types\n{} {}\n255\n", pgm.width, pgm.height).into_bytes();
    out.extend_from_slice(&pgm.pixels);
    std::fs::write(path, out).map_err(|e| MapError::new(path, format!("cannot write: {e}")))
}

struct Header<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl Header<'_> {
    fn skip_space_and_comments(&mut self) {
        while self.pos < self.bytes.len() {
            match self.bytes[self.pos] {
                b'#' => {
                    while self.pos < self.bytes.len() && self.bytes[self.pos] != b'\n' {
                        self.pos += 1;
                    }
                }
                b if b.is_ascii_whitespace() => self.pos += 1,
                _ => return,
            }
        }
    }

    fn number(&mut self, what: &str) -> Result<usize, String> {
        self.skip_space_and_comments();
        let start = self.pos;
        while self.pos < self.bytes.len() && self.bytes[self.pos].is_ascii_digit() {
            self.pos += 1;
        }
        if start == self.pos {
            return Err(format!("expected the {what} (a number) at byte {start}"));
        }
        std::str::from_utf8(&self.bytes[start..self.pos])
            .ok()
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| format!("{what} at byte {start} is too large"))
    }
}

/// Parses P5/P2 bytes.
pub fn parse_pgm(bytes: &[u8]) -> Result<Pgm, String> {
    let magic = bytes.get(..2).ok_or("file is too short for a PGM header")?;
    let binary = match magic {
        b"P5" => true,
        b"P2" => false,
        _ => return Err(format!("bad magic {:?}: expected P5 (binary) or P2 (ASCII) greymap", String::from_utf8_lossy(magic))),
    };
    let mut h = Header { bytes, pos: 2 };
    let width = h.number("width")?;
    let height = h.number("height")?;
    let max_value = h.number("maximum value")?;
    if width == 0 || height == 0 {
        return Err(format!("image size {width} × {height} is empty"));
    }
    if max_value == 0 || max_value > 255 {
        return Err(format!("maximum value {max_value} is not supported (8-bit greymaps only: 1…255)"));
    }
    let count = width.checked_mul(height).ok_or("image size overflows")?;
    let pixels = if binary {
        // Exactly one whitespace byte separates the header from the raster.
        let start = h.pos + 1;
        let raster = bytes.get(start..).unwrap_or(&[]);
        if raster.len() < count {
            return Err(format!(
                "truncated pixels: {width} × {height} needs {count} bytes after the header, the file has {}",
                raster.len()
            ));
        }
        if raster.len() > count {
            return Err(format!("{} bytes after the {count} pixels of a {width} × {height} image: wrong size", raster.len() - count));
        }
        raster.to_vec()
    } else {
        let mut pixels = Vec::with_capacity(count);
        for i in 0..count {
            let v = h.number("pixel").map_err(|_| format!("truncated pixels: found {i} of {count} ({width} × {height})"))?;
            if v > max_value {
                return Err(format!("pixel {i} is {v}, above the maximum value {max_value}"));
            }
            pixels.push(v as u8);
        }
        h.skip_space_and_comments();
        if h.pos < bytes.len() {
            return Err(format!("unexpected data at byte {} after {count} pixels: wrong size", h.pos));
        }
        pixels
    };
    if let Some((i, &v)) = pixels.iter().enumerate().find(|(_, &v)| v as usize > max_value) {
        return Err(format!("pixel {i} is {v}, above the maximum value {max_value}"));
    }
    Ok(Pgm { width, height, max_value: max_value as u16, pixels })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ascii_with_comments() {
        let pgm = parse_pgm(b"P2\n# a comment\n3 2\n# another\n255\n0 1 2\n3 4 255\n").unwrap();
        assert_eq!((pgm.width, pgm.height), (3, 2));
        assert_eq!(pgm.pixels, vec![0, 1, 2, 3, 4, 255]);
    }

    #[test]
    fn binary_truncated_and_oversized() {
        let err = parse_pgm(b"P5 2 2 255\n\x00\x01\x02").unwrap_err();
        assert!(err.contains("truncated pixels"), "{err}");
        let err = parse_pgm(b"P5 2 2 255\n\x00\x01\x02\x03\x04").unwrap_err();
        assert!(err.contains("wrong size"), "{err}");
    }

    #[test]
    fn bad_magic_and_depth() {
        assert!(parse_pgm(b"P6 1 1 255\n\x00").unwrap_err().contains("bad magic"));
        assert!(parse_pgm(b"P5 1 1 65535\n\x00\x00").unwrap_err().contains("8-bit"));
        assert!(parse_pgm(b"P").unwrap_err().contains("too short"));
        assert!(parse_pgm(b"P5 x").unwrap_err().contains("width"));
    }
}
