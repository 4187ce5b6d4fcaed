//! Bytes to lines.
//!
//! A [`LineFramer`] accumulates bytes until `\n` (a preceding `\r` is dropped) and hands out
//! each complete line. A line longer than the capacity is discarded up to its newline and
//! counted as overlong; a line that is not UTF-8 is counted as malformed. The bytes before
//! the first newline after a (re)open are a partial line and are discarded (call
//! [`LineFramer::resync`] after opening a port). Fixed capacity: no allocation.

/// Longest line accepted, bytes. A DWM1001 `lec` line with 4 anchors is about 150 bytes; 16
/// anchors fit comfortably.
pub const MAX_LINE: usize = 1024;

/// What a framer discarded.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FramerStats {
    /// Complete lines handed out.
    pub lines: u64,
    /// Lines longer than [`MAX_LINE`], discarded.
    pub overlong: u64,
    /// Lines that were not UTF-8, discarded.
    pub not_utf8: u64,
    /// Partial lines discarded at a resync.
    pub partial: u64,
}

/// Splits a byte stream into lines.
#[derive(Debug, Clone)]
pub struct LineFramer {
    buf: [u8; MAX_LINE],
    len: usize,
    overflowing: bool,
    syncing: bool,
    stats: FramerStats,
}

impl Default for LineFramer {
    fn default() -> Self {
        Self::new()
    }
}

impl LineFramer {
    /// A framer that starts synchronised (the first byte begins a line).
    pub const fn new() -> Self {
        Self {
            buf: [0; MAX_LINE],
            len: 0,
            overflowing: false,
            syncing: false,
            stats: FramerStats {
                lines: 0,
                overlong: 0,
                not_utf8: 0,
                partial: 0,
            },
        }
    }

    /// Forget the buffered bytes and discard everything up to the next newline (after a port
    /// was (re)opened, the first line is most likely partial).
    pub fn resync(&mut self) {
        if self.len > 0 {
            self.stats.partial += 1;
        }
        self.len = 0;
        self.overflowing = false;
        self.syncing = true;
    }

    /// Counters so far.
    pub fn stats(&self) -> FramerStats {
        self.stats
    }

    /// Feed bytes; `on_line` is called with each complete line (without the line end).
    pub fn push(&mut self, bytes: &[u8], mut on_line: impl FnMut(&str)) {
        for &b in bytes {
            if b == b'\n' {
                if self.syncing {
                    self.syncing = false;
                    self.stats.partial += 1;
                } else if self.overflowing {
                    self.overflowing = false;
                    self.stats.overlong += 1;
                } else {
                    let mut end = self.len;
                    if end > 0 && self.buf[end - 1] == b'\r' {
                        end -= 1;
                    }
                    match std::str::from_utf8(&self.buf[..end]) {
                        Ok(line) => {
                            self.stats.lines += 1;
                            on_line(line);
                        }
                        Err(_) => self.stats.not_utf8 += 1,
                    }
                }
                self.len = 0;
                continue;
            }
            if self.syncing || self.overflowing {
                continue;
            }
            if self.len == MAX_LINE {
                self.overflowing = true;
                self.len = 0;
                continue;
            }
            self.buf[self.len] = b;
            self.len += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn lines(f: &mut LineFramer, bytes: &[u8]) -> Vec<String> {
        let mut v = Vec::new();
        f.push(bytes, |l| v.push(l.to_string()));
        v
    }

    #[test]
    fn splits_across_chunks_and_drops_cr() {
        let mut f = LineFramer::new();
        assert!(lines(&mut f, b"DIST,1,AN0").is_empty());
        assert_eq!(
            lines(&mut f, b",1,2\r\nnext\n"),
            vec!["DIST,1,AN0,1,2", "next"]
        );
        assert_eq!(f.stats().lines, 2);
    }

    #[test]
    fn overlong_and_binary_lines_are_counted() {
        let mut f = LineFramer::new();
        let long = vec![b'x'; MAX_LINE + 10];
        assert!(lines(&mut f, &long).is_empty());
        assert_eq!(lines(&mut f, b"\nok\n\xff\xfe\n"), vec!["ok"]);
        assert_eq!(f.stats().overlong, 1);
        assert_eq!(f.stats().not_utf8, 1);
    }

    #[test]
    fn resync_discards_the_partial_first_line() {
        let mut f = LineFramer::new();
        lines(&mut f, b"half a li");
        f.resync();
        assert_eq!(lines(&mut f, b"ne\nfull\n"), vec!["full"]);
        assert_eq!(f.stats().partial, 2);
    }

    proptest! {
        #[test]
        fn never_panics_and_never_yields_a_newline(chunks in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..300), 0..20)) {
            let mut f = LineFramer::new();
            for c in &chunks {
                f.push(c, |l| assert!(!l.contains('\n') && l.len() <= MAX_LINE));
            }
        }
    }
}
