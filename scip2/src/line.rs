//! Incremental line reader: bytes in, lines out, bounded memory, never panics (scip2.md §5:
//! like urg_library, CR or LF ends a line; CR LF counts as one terminator).

/// Longest line kept (data lines are 65 characters; VV/II text lines about 60).
pub const MAX_LINE: usize = 128;

/// One line from the reader.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Line<'a> {
    /// A line without its terminator (possibly empty: the end of a reply).
    Text(&'a [u8]),
    /// A line longer than [`MAX_LINE`]; its bytes were discarded.
    TooLong,
}

/// Splits a byte stream into lines.
#[derive(Debug, Clone)]
pub struct LineReader {
    buf: [u8; MAX_LINE],
    len: usize,
    overflowed: bool,
    after_cr: bool,
}

impl Default for LineReader {
    fn default() -> Self {
        LineReader::new()
    }
}

impl LineReader {
    /// An empty reader.
    pub const fn new() -> LineReader {
        LineReader { buf: [0; MAX_LINE], len: 0, overflowed: false, after_cr: false }
    }

    /// Forgets a partial line (after a reconnect or a stall).
    pub fn reset(&mut self) {
        self.len = 0;
        self.overflowed = false;
        self.after_cr = false;
    }

    /// Bytes of the unfinished line.
    pub fn pending(&self) -> usize {
        self.len
    }

    /// Feeds one byte; returns a line when `byte` ends one.
    #[inline]
    pub fn push(&mut self, byte: u8) -> Option<Line<'_>> {
        let after_cr = std::mem::replace(&mut self.after_cr, false);
        match byte {
            b'\n' if after_cr => None,
            b'\n' | b'\r' => {
                self.after_cr = byte == b'\r';
                let len = std::mem::replace(&mut self.len, 0);
                if std::mem::replace(&mut self.overflowed, false) {
                    return Some(Line::TooLong);
                }
                Some(Line::Text(&self.buf[..len]))
            }
            _ => {
                if self.len < MAX_LINE {
                    self.buf[self.len] = byte;
                    self.len += 1;
                } else {
                    self.overflowed = true;
                }
                None
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(input: &[u8]) -> Vec<Option<Vec<u8>>> {
        let mut r = LineReader::new();
        let mut out = Vec::new();
        for &b in input {
            match r.push(b) {
                Some(Line::Text(t)) => out.push(Some(t.to_vec())),
                Some(Line::TooLong) => out.push(None),
                None => {}
            }
        }
        out
    }

    #[test]
    fn lf_cr_and_crlf_end_lines() {
        let got = lines(b"QT\n00P\n\nVV\r\nab\rcd\r\r\n");
        let want: Vec<Option<Vec<u8>>> =
            [&b"QT"[..], b"00P", b"", b"VV", b"ab", b"cd", b""].iter().map(|s| Some(s.to_vec())).collect();
        assert_eq!(got, want);
    }

    #[test]
    fn overlong_lines_are_reported_once_and_the_next_line_is_clean() {
        let mut input = vec![b'x'; MAX_LINE + 10];
        input.extend_from_slice(b"\nQT\n");
        assert_eq!(lines(&input), vec![None, Some(b"QT".to_vec())]);
    }
}
