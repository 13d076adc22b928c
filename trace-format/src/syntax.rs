//! The line and record syntax: non-comment lines, words separated by one space, `f32`
//! values as eight lower-case hexadecimal digits of their bit pattern (`f64` values as
//! sixteen), and errors that name the line.

use crate::{MAGIC, PLANT_VERSION, VERSION};
use std::fmt;

/// A trace that could not be read: the line the problem is on and what it is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParseError {
    /// The line the problem is on, counted from 1 over every line of the text,
    /// comments included; for a trace that ends too early, the line after its last
    /// record.
    pub line: usize,
    /// What is wrong, in words.
    pub problem: String,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}: {}", self.line, self.problem)
    }
}

impl std::error::Error for ParseError {}

/// The bit pattern of `x` as eight lower-case hexadecimal digits, as a trace writes
/// every `f32`.
///
/// ```
/// assert_eq!(trace_format::hex(1.0), "3f800000");
/// assert_eq!(trace_format::hex(-0.0), "80000000");
/// ```
pub fn hex(x: f32) -> String {
    format!("{:08x}", x.to_bits())
}

/// The `f32` whose bit pattern is `word`, which must be exactly eight lower-case
/// hexadecimal digits (the form [`hex`] writes); `None` for anything else.
///
/// ```
/// assert_eq!(trace_format::parse_hex("3f800000"), Some(1.0));
/// assert_eq!(trace_format::parse_hex("3F800000"), None);
/// assert_eq!(trace_format::parse_hex("3f80000"), None);
/// ```
pub fn parse_hex(word: &str) -> Option<f32> {
    let digits_ok = word.len() == 8 && word.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'));
    digits_ok
        .then(|| u32::from_str_radix(word, 16).ok())
        .flatten()
        .map(f32::from_bits)
}

/// The bit pattern of `x` as sixteen lower-case hexadecimal digits, as a generic
/// plant's trace writes the `f64` parameters of its plant.
///
/// ```
/// assert_eq!(trace_format::hex64(1.0), "3ff0000000000000");
/// assert_eq!(trace_format::hex64(0.05), "3fa999999999999a");
/// ```
pub fn hex64(x: f64) -> String {
    format!("{:016x}", x.to_bits())
}

/// The `f64` whose bit pattern is `word`, which must be exactly sixteen lower-case
/// hexadecimal digits (the form [`hex64`] writes); `None` for anything else.
///
/// ```
/// assert_eq!(trace_format::parse_hex64("3ff0000000000000"), Some(1.0));
/// assert_eq!(trace_format::parse_hex64("3f800000"), None);
/// ```
pub fn parse_hex64(word: &str) -> Option<f64> {
    let digits_ok =
        word.len() == 16 && word.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'));
    digits_ok
        .then(|| u64::from_str_radix(word, 16).ok())
        .flatten()
        .map(f64::from_bits)
}

/// The records of a trace text: its lines, without the comment lines (those starting
/// with `#`), each with its line number.
#[derive(Clone, Debug)]
pub struct Lines<'a> {
    lines: std::iter::Peekable<std::iter::Enumerate<std::str::Lines<'a>>>,
    line_number: usize,
}

impl<'a> Lines<'a> {
    /// The records of `text`, before the first.
    pub fn new(text: &'a str) -> Self {
        Self {
            lines: text.lines().enumerate().peekable(),
            line_number: 0,
        }
    }

    /// The line number of the last record read (0 before the first).
    pub fn line_number(&self) -> usize {
        self.line_number
    }

    fn skip_comments(&mut self) {
        while let Some((_, line)) = self.lines.peek() {
            if line.starts_with('#') {
                self.lines.next();
            } else {
                break;
            }
        }
    }

    /// The first word of the next record, if there is one, without reading it.
    pub fn peek_keyword(&mut self) -> Option<&'a str> {
        self.skip_comments();
        self.lines
            .peek()
            .and_then(|(_, line)| line.split(' ').next())
    }

    /// The next record, if there is one.
    pub fn next_record(&mut self) -> Option<Record<'a>> {
        self.skip_comments();
        let (i, line) = self.lines.next()?;
        self.line_number = i + 1;
        Some(Record {
            words: line.split(' '),
            line: i + 1,
        })
    }

    /// The next record, which must exist: `what` names it in the error ("the trace ends
    /// before its `what` line", on the line after the last record).
    pub fn record(&mut self, what: &str) -> Result<Record<'a>, ParseError> {
        let line = self.line_number + 1;
        self.next_record().ok_or_else(|| ParseError {
            line,
            problem: format!("the trace ends before its {what} line"),
        })
    }

    /// The version line `ocd-mpc-trace <version>`, which must name [`VERSION`] (a car
    /// trace).
    pub fn header(&mut self) -> Result<(), ParseError> {
        self.header_version(VERSION)
    }

    /// The version line `ocd-mpc-trace <version>`, which must name `expected`.
    pub fn header_version(&mut self, expected: u32) -> Result<(), ParseError> {
        let mut r = self.record("version")?;
        r.keyword(MAGIC)?;
        let version: u32 = r.number("version")?;
        if version != expected {
            let what = match version {
                VERSION => " (a car trace: `Trace::parse` reads it)",
                PLANT_VERSION => " (a generic plant's trace: `PlantTrace::parse` reads it)",
                _ => "",
            };
            return Err(r.error(format!(
                "format version {version}; this reader reads version {expected}{what}"
            )));
        }
        r.finish()
    }

    /// The version the version line `ocd-mpc-trace <version>` names, whatever it is.
    pub fn version(&mut self) -> Result<u32, ParseError> {
        let mut r = self.record("version")?;
        r.keyword(MAGIC)?;
        let version: u32 = r.number("version")?;
        r.finish()?;
        Ok(version)
    }

    /// A record `<keyword> <word>`: its word.
    pub fn single(&mut self, keyword: &str) -> Result<&'a str, ParseError> {
        let mut r = self.record(keyword)?;
        r.keyword(keyword)?;
        let w = r.word(keyword)?;
        r.finish()?;
        Ok(w)
    }

    /// A record `<keyword> <number>`: its number.
    pub fn single_number<T: std::str::FromStr>(&mut self, keyword: &str) -> Result<T, ParseError> {
        let mut r = self.record(keyword)?;
        r.keyword(keyword)?;
        let n = r.number(keyword)?;
        r.finish()?;
        Ok(n)
    }

    /// Reads the last record, `end`, and checks that nothing follows it.
    pub fn end(&mut self) -> Result<(), ParseError> {
        let mut r = self.record("end")?;
        r.keyword("end")?;
        r.finish()?;
        self.finish()
    }

    /// Checks that no record is left (after the last, `end`).
    pub fn finish(&mut self) -> Result<(), ParseError> {
        match self.next_record() {
            None => Ok(()),
            Some(extra) => Err(extra.error("text after `end`".into())),
        }
    }
}

/// The words of one record, read from the left; `what` in each method names the word
/// in the error if it is missing or malformed.
#[derive(Clone, Debug)]
pub struct Record<'a> {
    words: std::str::Split<'a, char>,
    line: usize,
}

impl<'a> Record<'a> {
    /// The words that end a `step` record, in both formats: `ok`, or `fault NAME` (the
    /// name of the planner's error, ASCII letters and digits); `None` for `ok`.
    pub fn fault(&mut self) -> Result<Option<String>, ParseError> {
        match self.word("ok or fault")? {
            "ok" => Ok(None),
            "fault" => {
                let name = self.word("fault name")?;
                if !name.bytes().all(|b| b.is_ascii_alphanumeric()) {
                    return Err(self.error(format!(
                        "fault name {name:?}: expected ASCII letters and digits"
                    )));
                }
                Ok(Some(name.to_owned()))
            }
            other => Err(self.error(format!("{other:?}: expected ok or fault NAME"))),
        }
    }

    /// The record's line number (from 1).
    pub fn line(&self) -> usize {
        self.line
    }

    /// An error on this record's line.
    pub fn error(&self, problem: String) -> ParseError {
        ParseError {
            line: self.line,
            problem,
        }
    }

    /// The next word, which must not be empty.
    pub fn word(&mut self, what: &str) -> Result<&'a str, ParseError> {
        match self.words.next() {
            Some(w) if !w.is_empty() => Ok(w),
            _ => Err(self.error(format!("missing {what}"))),
        }
    }

    /// The next word, if any is left (possibly empty, between two spaces).
    pub fn next_word(&mut self) -> Option<&'a str> {
        self.words.next()
    }

    /// The next word, which must be `expected`.
    pub fn keyword(&mut self, expected: &str) -> Result<(), ParseError> {
        let w = self.word(expected)?;
        if w == expected {
            Ok(())
        } else {
            Err(self.error(format!("expected `{expected}`, found `{w}`")))
        }
    }

    /// The next word as a number (by [`str::parse`]).
    pub fn number<T: std::str::FromStr>(&mut self, what: &str) -> Result<T, ParseError> {
        let w = self.word(what)?;
        w.parse()
            .map_err(|_| self.error(format!("{what} {w:?} is not a valid number")))
    }

    fn hex_word(&self, what: &str, w: &str) -> Result<f32, ParseError> {
        parse_hex(w).ok_or_else(|| {
            self.error(format!(
                "{what} {w:?} is not an f32 bit pattern (eight hex digits)"
            ))
        })
    }

    /// The next word as an `f32` bit pattern ([`parse_hex`]).
    pub fn f32(&mut self, what: &str) -> Result<f32, ParseError> {
        let w = self.word(what)?;
        self.hex_word(what, w)
    }

    /// The next word as an `f64` bit pattern ([`parse_hex64`]).
    pub fn f64(&mut self, what: &str) -> Result<f64, ParseError> {
        let w = self.word(what)?;
        parse_hex64(w).ok_or_else(|| {
            self.error(format!(
                "{what} {w:?} is not an f64 bit pattern (sixteen hex digits)"
            ))
        })
    }

    /// A named field: the word `name`, then an `f32` bit pattern.
    pub fn named_f32(&mut self, name: &str) -> Result<f32, ParseError> {
        self.keyword(name)?;
        self.f32(name)
    }

    /// The next `D` words as `f32` bit patterns.
    pub fn f32_array<const D: usize>(&mut self, what: &str) -> Result<[f32; D], ParseError> {
        let mut out = [0.0; D];
        for x in out.iter_mut() {
            *x = self.f32(what)?;
        }
        Ok(out)
    }

    /// Every remaining word as an `f32` bit pattern (none is fine).
    pub fn f32_list(&mut self, what: &str) -> Result<Vec<f32>, ParseError> {
        let mut out = Vec::new();
        while let Some(w) = self.words.next() {
            out.push(self.hex_word(what, w)?);
        }
        Ok(out)
    }

    /// Checks that no word is left.
    pub fn finish(&mut self) -> Result<(), ParseError> {
        match self.words.next() {
            None => Ok(()),
            Some(w) => Err(self.error(format!("unexpected `{w}` at the end of the line"))),
        }
    }
}

/// The words that end a `step` line as both formats write them, after a space: ` ok`, or
/// ` fault NAME` ([`Record::fault`] reads them back).
pub(crate) fn fault_words(fault: &Option<String>) -> String {
    match fault {
        None => " ok".to_owned(),
        Some(name) => format!(" fault {name}"),
    }
}
