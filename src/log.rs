//! Reading count logs (docs/design.md §2): CSV with a header, columns matched by name in any
//! order (the rig's `[log]` table renames them), unknown columns ignored; or `--no-header`,
//! positional. Records are reused and fields parsed from bytes; every error names the
//! file, line and column and what was expected.

use std::cell::Cell;
use std::io::Read;

use crate::error::InputError;
use crate::input::{CsvInput, Header, Record, Source, Stream, WouldBlock, parse_finite};
use crate::rig::{RECEIVERS, Rig};
use crate::sensor::{Counts, RH_RANGE_PCT, TEMPERATURE_RANGE_C};
use crate::stages::Sample;

/// An encoder θ6 beyond two turns either way is not a reading of a joint limited to ±266°.
pub const MAX_ENCODER_DEG: f64 = 720.0;

/// Where each field of a sample is in a record.
#[derive(Debug, Clone)]
struct Columns {
    wrist: [usize; RECEIVERS],
    tool: [usize; RECEIVERS],
    time_s: Option<usize>,
    temp_c: Option<usize>,
    theta6_deg: Option<usize>,
    rh_pct: Option<usize>,
    /// Column names, for messages.
    names: Vec<String>,
    /// Fields a record must have (the header's width; the positional minimum without one).
    width: usize,
    /// Fields a record may have (a positional log may carry θ6 as one more).
    max_width: usize,
    /// The first of the count columns when they are side by side in order (the wrist's,
    /// then the tool's), as a log mostly has them: read together.
    counts_from: Option<usize>,
}

/// The first of the count columns `wrist` and `tool` when they are side by side in order.
fn side_by_side(wrist: &[usize; RECEIVERS], tool: &[usize; RECEIVERS]) -> Option<usize> {
    let first = wrist[0];
    wrist
        .iter()
        .chain(tool)
        .enumerate()
        .all(|(k, &col)| col == first + k)
        .then_some(first)
}

/// A count log being read, one block of samples at a time.
pub struct LogReader<R: Read> {
    csv: CsvInput<R>,
    columns: Columns,
    /// Index of the next data row (0-based), the time when the log has none.
    row: u64,
    default_temp_c: f64,
    /// A record read ahead (the first data row of a header-less log).
    pending: bool,
    delimiter: u8,
    /// The last air temperature parsed and its field as read (up to eight bytes, in a
    /// word, and its length): a log's temperature mostly stays the same from row to row,
    /// so it is parsed once, not every row.
    last_temp: Cell<Option<((u64, usize), f64)>>,
}

impl LogReader<Stream> {
    /// The length of the input in bytes when it is a plain file (for progress).
    pub fn input_len(&self) -> Option<u64> {
        self.csv.input().file_len()
    }
}

impl<R: Read + WouldBlock> LogReader<R> {
    /// Like [`LogReader::read_block`], but stops early, with at least one sample, where
    /// reading on would wait for input that has not arrived (a slow pipe): returns how
    /// many samples, and whether it stopped for that reason. What is read, and so the
    /// output, is the same either way; only when it is handed on differs.
    pub fn read_available(&mut self, out: &mut Vec<Sample>, max: usize) -> Result<(usize, bool), InputError> {
        if !self.csv.can_block() {
            return Ok((self.read_block(out, max)?, false));
        }
        let mut n = 0;
        while n < max {
            if n > 0 && !self.pending && self.csv.would_block() {
                return Ok((n, true));
            }
            if self.read_block(out, 1)? == 0 {
                break;
            }
            n += 1;
        }
        Ok((n, false))
    }
}

impl<R: Read> std::fmt::Debug for LogReader<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogReader")
            .field("file", &self.csv.file())
            .field("row", &self.row)
            .finish()
    }
}

/// The columns of a header-less log, in order (the table of docs/design.md §2).
fn positional_names() -> Vec<String> {
    let mut v = vec!["time_s".to_string(), "temp_c".to_string()];
    v.extend((1..=RECEIVERS).map(|k| format!("wrist{k}")));
    v.extend((1..=RECEIVERS).map(|k| format!("tool{k}")));
    v.push("theta6_deg".to_string());
    v
}

/// Opens a log (a file, or stdin).
pub fn open(source: &Source, rig: &Rig, no_header: bool) -> Result<LogReader<Stream>, InputError> {
    LogReader::new(source.open()?, source.name(), rig, no_header)
}

impl<R: Read> LogReader<R> {
    /// Reads the header (unless `no_header`) and maps the columns.
    pub fn new(reader: R, file: String, rig: &Rig, no_header: bool) -> Result<LogReader<R>, InputError> {
        let mut csv = CsvInput::new(reader, file, rig.log.delimiter);
        let header = csv.header(|| {
            if no_header {
                positional_names().join(", ")
            } else {
                let mut v: Vec<String> = rig.log.wrist.iter().chain(rig.log.tool.iter()).cloned().collect();
                v.push(format!(
                    "optional {}, {}, {}",
                    rig.log.time_s, rig.log.temp_c, rig.log.theta6_deg
                ));
                v.join(", ")
            }
        })?;
        let columns = if no_header {
            let names = positional_names();
            let wrist = std::array::from_fn(|k| 2 + k);
            let tool = std::array::from_fn(|k| 2 + RECEIVERS + k);
            Columns {
                time_s: Some(0),
                temp_c: Some(1),
                counts_from: side_by_side(&wrist, &tool),
                wrist,
                tool,
                theta6_deg: Some(2 + 2 * RECEIVERS),
                rh_pct: None,
                width: 2 + 2 * RECEIVERS,
                max_width: 3 + 2 * RECEIVERS,
                names,
            }
        } else {
            header_columns(&header, rig, csv.file())?
        };
        Ok(LogReader {
            csv,
            columns,
            row: 0,
            default_temp_c: rig.sensor.temperature_c,
            pending: no_header,
            delimiter: rig.log.delimiter,
            last_temp: Cell::new(None),
        })
    }

    /// Appends up to `max` samples to `out`; returns how many (0 at the end of the log).
    pub fn read_block(&mut self, out: &mut Vec<Sample>, max: usize) -> Result<usize, InputError> {
        let mut n = 0;
        while n < max {
            if self.pending {
                self.pending = false;
            } else if !self.csv.next_record()? {
                break;
            }
            out.push(self.parse()?);
            self.row += 1;
            n += 1;
        }
        Ok(n)
    }

    /// Bytes of the input read so far (decompressed, for a gzip file).
    pub fn bytes_read(&mut self) -> u64 {
        self.csv.bytes_read()
    }

    fn field_error(&self, col: usize, expected: &'static str) -> InputError {
        InputError::Field {
            file: self.csv.file().to_string(),
            line: self.csv.line(),
            column: col + 1,
            name: self.columns.names.get(col).cloned().unwrap_or_default(),
            expected,
            found: self.csv.field_text(col),
        }
    }

    fn parse(&self) -> Result<Sample, InputError> {
        let c = &self.columns;
        let fields = self.csv.record();
        // The record's fields without the spaces around them (as CsvInput::field gives them).
        let record = Trimmed(fields);
        let (file, line) = (self.csv.file(), self.csv.line());
        let len = fields.len();
        if len < c.width {
            // A quote left open swallows the rest of the file into one field, delimiters
            // and newlines included: say so rather than "short row".
            let delimiter = self.delimiter;
            if let Some(col) = fields
                .iter()
                .position(|f| f.contains(&b'\n') || f.contains(&b'\r') || f.contains(&delimiter))
            {
                return Err(InputError::UnclosedQuote {
                    file: file.to_string(),
                    line,
                    column: col + 1,
                });
            }
        }
        self.csv.check_width(&c.names, c.width, c.max_width)?;
        let words = match c.counts_from {
            Some(first) => fields.words::<COUNTS>(first),
            None => (|| {
                let mut words = [([0; 8], 0); COUNTS];
                for (w, &col) in words.iter_mut().zip(c.wrist.iter().chain(&c.tool)) {
                    *w = fields.word(col)?;
                }
                Some(words)
            })(),
        };
        let (wrist, tool) = match words.as_ref().and_then(plain_counts) {
            Some([wrist, tool]) => (wrist, tool),
            // A field that is not 0 to 8 digits: each one is read on its own, in this
            // order, so that the error is the one it always was.
            _ => {
                let count = |col: usize| -> Result<u32, InputError> {
                    parse_count(record.field(col))
                        .ok_or_else(|| self.field_error(col, "a non-negative integer count (empty or 0 for no echo)"))
                };
                let mut wrist = [0u32; RECEIVERS];
                let mut tool = [0u32; RECEIVERS];
                for k in 0..RECEIVERS {
                    wrist[k] = count(c.wrist[k])?;
                    tool[k] = count(c.tool[k])?;
                }
                (wrist, tool)
            }
        };
        let time_s = match c.time_s {
            Some(col) => parse_finite(record.field(col)).ok_or_else(|| self.field_error(col, "a time in seconds"))?,
            None => self.row as f64,
        };
        let temp_c = match c.temp_c {
            Some(col) => {
                // The field's bytes as they are (a field of eight bytes or fewer).
                let key = fields.word(col).filter(|&(_, len)| len <= 8).map(|(word, len)| {
                    (
                        u64::from_le_bytes(word) & u64::MAX.checked_shr(64 - 8 * len as u32).unwrap_or(0),
                        len,
                    )
                });
                match self.last_temp.get() {
                    Some((last, t)) if key == Some(last) => t,
                    _ if record.field(col).is_empty() => self.default_temp_c,
                    _ => {
                        let t = parse_finite(record.field(col))
                            .filter(|t| TEMPERATURE_RANGE_C.contains(t))
                            .ok_or_else(|| self.field_error(col, "an air temperature in °C, from -100 to 200"))?;
                        self.last_temp.set(key.map(|k| (k, t)));
                        t
                    }
                }
            }
            None => self.default_temp_c,
        };
        let rh_pct = match c.rh_pct {
            Some(col) if record.field(col).is_empty() => None,
            Some(col) => Some(
                parse_finite(record.field(col))
                    .filter(|h| RH_RANGE_PCT.contains(h))
                    .ok_or_else(|| self.field_error(col, "a relative humidity in %, from 0 to 100"))?,
            ),
            None => None,
        };
        let theta6_rad = match c.theta6_deg {
            Some(col) if col < len && !record.field(col).is_empty() => Some(
                parse_finite(record.field(col))
                    .filter(|t| t.abs() <= MAX_ENCODER_DEG)
                    .ok_or_else(|| self.field_error(col, "an angle in degrees, within ±720"))?
                    .to_radians(),
            ),
            _ => None,
        };
        Ok(Sample {
            time_s,
            temp_c,
            wrist: Counts(wrist),
            tool: Counts(tool),
            theta6_rad,
            rh_pct,
        })
    }
}

/// A record whose fields are taken without the spaces around them.
struct Trimmed<'a>(Record<'a>);

impl<'a> Trimmed<'a> {
    #[inline]
    fn field(&self, col: usize) -> &'a [u8] {
        self.0.get(col).unwrap_or_default().trim_ascii()
    }
}

/// The counts of the wrist's and the tool's receivers in a row.
const COUNTS: usize = 2 * RECEIVERS;

/// The counts in the fields whose [`Record::word`]s are `words` (the wrist's, then the
/// tool's) when each is 0 to 8 digits (as loggers write them; empty is 0), four at a
/// time ([`four_counts`]); `None` when one is not, for [`parse_count`] to read.
#[inline(always)]
fn plain_counts(words: &[([u8; 8], usize); COUNTS]) -> Option<[[u32; RECEIVERS]; 2]> {
    let mut out = [[0u32; RECEIVERS]; 2];
    let quads = out.as_flattened_mut().as_chunks_mut::<4>().0;
    for (words, out) in words.as_chunks::<4>().0.iter().zip(quads) {
        let mut fit = true;
        let digits = words.map(|(word, len)| {
            fit &= len <= 8;
            digit_word(word, len)
        });
        if !fit {
            return None;
        }
        *out = four_counts(digits)?;
    }
    Some(out)
}

/// The first `len` bytes of `word` (a field), less '0' each, moved up so that the last
/// is the top byte, with zeros below the first: if they are digits, the digits of an
/// eight-digit number with leading zeros, most significant first. Any `len` over 8
/// gives a meaningless word.
#[inline(always)]
fn digit_word(word: [u8; 8], len: usize) -> u64 {
    // A byte that is not a digit borrows from the ones after it only, so each byte up to
    // the first that is not a digit is its value, and that one is over 9.
    let v = u64::from_le_bytes(word).wrapping_sub(0x3030_3030_3030_3030);
    // Up by 64 - 8 len bits in two equal shifts, so that an empty field's 64 give zero.
    let half = 32u32.wrapping_sub((len as u32).wrapping_mul(4));
    v.wrapping_shl(half).wrapping_shl(half)
}

/// The numbers four [`digit_word`]s write, if every byte of them is a digit (0 to 9), in
/// SSE2 (in every x86-64 CPU): the pairs of digits, fours and eights of each word are
/// combined at once, as simdjson and fast_float do with SSSE3.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn four_counts(words: [u64; 4]) -> Option<[u32; 4]> {
    use std::arch::x86_64::*;
    // SAFETY: SSE2 is in the baseline x86-64 target; the store is of 16 bytes into a
    // [u32; 4], unaligned (which it allows).
    unsafe {
        let a = _mm_set_epi64x(words[1] as i64, words[0] as i64);
        let b = _mm_set_epi64x(words[3] as i64, words[2] as i64);
        let nine = _mm_set1_epi8(9);
        let highest = _mm_max_epu8(_mm_max_epu8(a, b), nine);
        if _mm_movemask_epi8(_mm_cmpeq_epi8(highest, nine)) != 0xffff {
            return None;
        }
        // In 16 bits, each pair of digits (the first the higher): 10 a + b.
        let pairs = |v| {
            let high = _mm_and_si128(v, _mm_set1_epi16(0xff));
            _mm_add_epi16(_mm_mullo_epi16(high, _mm_set1_epi16(10)), _mm_srli_epi16(v, 8))
        };
        // In 32 bits, each four: 100 a + b (the multipliers 100 and 1 in 16 bits each).
        let fours = |v| _mm_madd_epi16(pairs(v), _mm_set1_epi32(1 << 16 | 100));
        // Each eight: 10⁴ a + b, from the fours packed into 16 bits (they are below 10⁴).
        let eights = _mm_madd_epi16(_mm_packs_epi32(fours(a), fours(b)), _mm_set1_epi32(1 << 16 | 10_000));
        let mut out = [0u32; 4];
        _mm_storeu_si128(out.as_mut_ptr().cast(), eights);
        Some(out)
    }
}

/// [`four_counts`] a digit at a time: on other targets, and the reference of its test.
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
fn four_counts_bytewise(words: [u64; 4]) -> Option<[u32; 4]> {
    let mut out = [0u32; 4];
    for (n, w) in out.iter_mut().zip(words) {
        let digits = w.to_le_bytes();
        if digits.iter().any(|&d| d > 9) {
            return None;
        }
        *n = digits.iter().fold(0, |n, &d| n * 10 + u32::from(d));
    }
    Some(out)
}

#[cfg(not(target_arch = "x86_64"))]
use four_counts_bytewise as four_counts;

fn header_columns(header: &Header, rig: &Rig, file: &str) -> Result<Columns, InputError> {
    let wants: Vec<&str> = rig
        .log
        .wrist
        .iter()
        .chain(rig.log.tool.iter())
        .map(String::as_str)
        .collect();
    let found = header.require(file, &wants, rig.log.delimiter)?;
    let wrist = std::array::from_fn(|k| found[k]);
    let tool = std::array::from_fn(|k| found[RECEIVERS + k]);
    Ok(Columns {
        counts_from: side_by_side(&wrist, &tool),
        wrist,
        tool,
        time_s: header.find(file, &rig.log.time_s)?,
        temp_c: header.find(file, &rig.log.temp_c)?,
        theta6_deg: header.find(file, &rig.log.theta6_deg)?,
        rh_pct: header.find(file, &rig.log.rh_pct)?,
        width: header.names.len(),
        max_width: header.names.len(),
        names: header.names.clone(),
    })
}

/// A count: digits (or a number with a zero fraction, as some loggers write); empty is 0,
/// "no echo". Values beyond u32 saturate (they are ≥ max_count: no echo either).
#[inline]
pub fn parse_count(field: &[u8]) -> Option<u32> {
    // Up to nine digits (the common case, empty included) cannot overflow a u32: one pass.
    if field.len() <= 9 {
        let mut v: u32 = 0;
        let mut digits = true;
        for &b in field {
            let d = b.wrapping_sub(b'0');
            digits &= d < 10;
            v = v.wrapping_mul(10).wrapping_add(u32::from(d));
        }
        if digits {
            return Some(v);
        }
    }
    if field.iter().all(u8::is_ascii_digit) {
        let mut v: u64 = 0;
        for &b in field {
            v = v.saturating_mul(10).saturating_add(u64::from(b - b'0'));
        }
        return Some(u32::try_from(v).unwrap_or(u32::MAX));
    }
    let x = parse_finite(field)?;
    (x >= 0.0 && x.fract() == 0.0).then(|| if x > f64::from(u32::MAX) { u32::MAX } else { x as u32 })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<Vec<Sample>, InputError> {
        let rig = Rig::default();
        let mut r = LogReader::new(text.as_bytes(), "t.csv".into(), &rig, false)?;
        let mut out = Vec::new();
        while r.read_block(&mut out, 2)? > 0 {}
        Ok(out)
    }

    const HEADER: &str = "time_s,temp_c,wrist1,wrist2,wrist3,wrist4,wrist5,wrist6,wrist7,wrist8,tool1,tool2,tool3,tool4,tool5,tool6,tool7,tool8";

    #[test]
    fn counts_parse_and_blocked_values_are_data() {
        assert_eq!(parse_count(b"1955"), Some(1955));
        assert_eq!(parse_count(b""), Some(0));
        assert_eq!(parse_count(b"1955.0"), Some(1955));
        assert_eq!(parse_count(b"99999999999"), Some(u32::MAX));
        for bad in [&b"-3"[..], b"1.5", b"abc", b"nan", b"1e999", b"0x10"] {
            assert_eq!(parse_count(bad), None, "{}", String::from_utf8_lossy(bad));
        }
        assert_eq!(parse_finite(b"inf"), None);
    }

    /// `parse_count` as it was before its one-pass fast path: the reference.
    fn parse_count_reference(field: &[u8]) -> Option<u32> {
        if field.is_empty() {
            return Some(0);
        }
        if field.iter().all(u8::is_ascii_digit) {
            let mut v: u64 = 0;
            for &b in field {
                v = v.saturating_mul(10).saturating_add(u64::from(b - b'0'));
            }
            return Some(u32::try_from(v).unwrap_or(u32::MAX));
        }
        let x = parse_finite(field)?;
        (x >= 0.0 && x.fract() == 0.0).then(|| if x > f64::from(u32::MAX) { u32::MAX } else { x as u32 })
    }

    #[test]
    fn counts_parse_as_they_did() {
        use proptest::prelude::*;
        let field = prop::collection::vec(prop::sample::select(b"0123456789/:.-+e ".to_vec()), 0..14);
        proptest!(ProptestConfig::with_cases(20_000), |(field in field)| {
            prop_assert_eq!(parse_count(&field), parse_count_reference(&field), "{}", String::from_utf8_lossy(&field));
        });
    }

    #[test]
    fn plain_counts_are_the_count_one_at_a_time() {
        use proptest::prelude::*;
        // A field of up to nine bytes, mostly digits, and the bytes after it in its word.
        let byte = prop_oneof![prop::sample::select(b"0123456789".to_vec()), any::<u8>()];
        proptest!(ProptestConfig::with_cases(20_000), |(word in prop::array::uniform8(byte), len in 0usize..=9)| {
            let field = &word[..len.min(8)];
            let plain = len <= 8 && field.iter().all(u8::is_ascii_digit);
            let want = plain.then(|| parse_count_reference(field)).flatten();
            let got = (len <= 8).then(|| four_counts([digit_word(word, len); 4])).flatten();
            prop_assert_eq!(got, want.map(|n| [n; 4]), "{:?} {}", word, len);
        });
    }

    #[test]
    fn four_counts_are_those_read_a_digit_at_a_time() {
        use proptest::prelude::*;
        // Words of digit values mostly, some with a byte over 9 (any byte, or just 10).
        let byte = prop_oneof![8 => 0u8..=9, 1 => Just(10u8), 1 => any::<u8>()];
        let word = prop::array::uniform8(byte).prop_map(u64::from_le_bytes);
        proptest!(ProptestConfig::with_cases(20_000), |(words in prop::array::uniform4(word))| {
            prop_assert_eq!(four_counts(words), four_counts_bytewise(words), "{:x?}", words);
        });
        assert_eq!(four_counts([0x0909_0909_0909_0909; 4]), Some([99_999_999; 4]));
    }

    #[test]
    fn counts_and_temperatures_read_from_rows_are_those_of_their_fields() {
        use proptest::prelude::*;
        // Counts as loggers write them, and fields the fast paths leave to parse_count:
        // spaces, decimals, signs, too many digits; some quoted (read by csv_core).
        // Rows of counts of 0 to 8 digits only (read four at a time) too.
        let digits = |n| prop::collection::vec(prop::sample::select(b"0123456789".to_vec()), 0..n);
        let other = prop::collection::vec(prop::sample::select(b"0123456789 .e-".to_vec()), 0..6);
        let count = (prop_oneof![3 => digits(11), 1 => other], prop::bool::weighted(0.1));
        let plain = (digits(9), prop::bool::weighted(0.02));
        let temp = prop::sample::select(vec![
            "20.000", "20.000", "19.5", " 20.000", "", "20.0001", "abc", "-300",
        ]);
        let counts = prop_oneof![prop::collection::vec(count, 16), prop::collection::vec(plain, 16)];
        let rows = prop::collection::vec((counts, temp), 1..4);
        // The counts side by side in order (read together), or the tool's first (read one
        // by one) and then other columns (digits too).
        let names = |kind: &str| {
            (1..=RECEIVERS)
                .map(|k| format!("{kind}{k}"))
                .collect::<Vec<_>>()
                .join(",")
        };
        let tool_first = format!("time_s,temp_c,{},{},{}", names("tool"), names("wrist"), names("x"));
        proptest!(ProptestConfig::with_cases(2000), |(rows in rows, crlf in any::<bool>(), swap in any::<bool>())| {
            let mut text = format!("{}\n", if swap { &tool_first } else { HEADER });
            for (fields, temp) in &rows {
                text += &format!("0,{temp}");
                let (wrist, tool) = fields.split_at(RECEIVERS);
                for (f, quoted) in if swap { tool.iter().chain(wrist) } else { wrist.iter().chain(tool) } {
                    let f = String::from_utf8(f.clone()).unwrap();
                    text += &if *quoted { format!(",\"{f}\"") } else { format!(",{f}") };
                }
                if swap {
                    text += &",9".repeat(RECEIVERS);
                }
                text += if crlf { "\r\n" } else { "\n" };
            }
            let want: Vec<(Vec<Option<u32>>, Option<f64>)> = rows
                .iter()
                .map(|(fields, temp)| {
                    let counts = fields.iter().map(|(f, _)| parse_count(f.trim_ascii())).collect();
                    let t = temp.trim();
                    let t = if t.is_empty() { Some(20.0) } else { parse_finite(t.as_bytes()).filter(|t| TEMPERATURE_RANGE_C.contains(t)) };
                    (counts, t)
                })
                .collect();
            match read(&text) {
                Ok(samples) => {
                    prop_assert_eq!(samples.len(), rows.len());
                    for (s, (counts, temp)) in samples.iter().zip(&want) {
                        let got: Vec<Option<u32>> = s.wrist.0.iter().chain(&s.tool.0).map(|&n| Some(n)).collect();
                        prop_assert_eq!(&got, counts);
                        prop_assert_eq!(Some(s.temp_c), *temp);
                    }
                }
                Err(_) => prop_assert!(want.iter().any(|(c, t)| t.is_none() || c.iter().any(Option::is_none))),
            }
        });
    }

    #[test]
    fn columns_in_any_order_unknown_ignored() {
        let text = "tool1,tool2,tool3,tool4,tool5,tool6,tool7,tool8,note,wrist1,wrist2,wrist3,wrist4,wrist5,wrist6,wrist7,wrist8\n\
                    11,12,13,14,15,16,17,18,hello,1,2,3,4,5,6,7,\n";
        let s = read(text).unwrap();
        assert_eq!(s[0].wrist.0, [1, 2, 3, 4, 5, 6, 7, 0]);
        assert_eq!(s[0].tool.0[7], 18);
        assert_eq!(s[0].time_s, 0.0);
        assert_eq!(s[0].temp_c, 20.0);
        assert_eq!(s[0].theta6_rad, None);
    }

    #[test]
    fn line_numbers_count_blank_lines_and_crlf() {
        let good = "0,20,1,2,3,4,5,6,7,8,1,2,3,4,5,6,7,8";
        let bad = "0,20,1,abc,3,4,5,6,7,8,1,2,3,4,5,6,7,8";
        let e = read(&format!("{HEADER}\n{good}\n\n{bad}\n")).unwrap_err();
        assert!(e.to_string().starts_with("t.csv:4:4:"), "{e}");
        let e = read(&format!("{HEADER}\r\n{good}\r\n\r\n\r\n{bad}\r\n")).unwrap_err();
        assert!(e.to_string().starts_with("t.csv:5:4:"), "{e}");
        let e = read(&format!("\n\n{HEADER}\n{bad}\n")).unwrap_err();
        assert!(e.to_string().starts_with("t.csv:4:4:"), "{e}");
    }

    #[test]
    fn errors_name_line_and_column() {
        let e = read(&format!(
            "{HEADER}\n0,20,1,2,3,4,5,6,7,8,1,2,3,4,5,6,7,8\n0.1,20,1,2,x3,4,5,6,7,8,1,2,3,4,5,6,7,8\n"
        ))
        .unwrap_err();
        assert!(e.to_string().starts_with("t.csv:3:5: column \"wrist3\""), "{e}");
        let e = read(&format!("{HEADER}\n0,20,1,2,3\n")).unwrap_err();
        assert!(
            e.to_string().starts_with("t.csv:2:6: row has 5 fields, expected 18"),
            "{e}"
        );
        let e = read("time_s,wrist1\n").unwrap_err();
        assert!(e.to_string().contains("missing required columns: wrist2"), "{e}");
        let e = read("").unwrap_err();
        assert!(e.to_string().contains("empty"), "{e}");
        let e = read(&format!("{HEADER}\n0,nan,1,2,3,4,5,6,7,8,1,2,3,4,5,6,7,8\n")).unwrap_err();
        assert!(e.to_string().starts_with("t.csv:2:2: column \"temp_c\""), "{e}");
        let e = read(&format!("{HEADER},wrist1\n")).unwrap_err();
        assert!(e.to_string().contains("appears twice"), "{e}");
    }
}
