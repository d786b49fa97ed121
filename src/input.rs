//! The one CSV reading layer: count logs, joint plans and trajectory tables all come in
//! through [`Source`] (a path, or `-` for stdin; gzip recognised by its magic bytes and
//! decompressed) and [`CsvInput`] (records with the line each starts on, a header with
//! positioned errors). Reading is bounded on any input: a line longer than
//! [`MAX_LINE_BYTES`] is an error naming its line, so `/dev/zero` fails at once.
//!
//! Lines are counted here, not by the csv crate: its counts go wrong after blank lines,
//! and an error must name the line a lab sees in its editor. `\n`, `\r\n` and a lone `\r`
//! each end a line.

use std::fs::File;
use std::io::{self, BufRead, BufReader, Read};

use std::path::{Path, PathBuf};

use crate::error::InputError;

/// The longest line (or quoted field) read, bytes. Lab logs have lines of about 100
/// bytes; anything near this is not a log.
pub const MAX_LINE_BYTES: u64 = 1 << 20;

/// Where an input comes from. `-` means stdin; this is the one place that says so.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    Stdin,
    File(PathBuf),
}

impl Source {
    /// `-` is stdin, anything else a path.
    pub fn from_arg(arg: impl AsRef<Path>) -> Source {
        let p = arg.as_ref();
        if p.as_os_str() == "-" {
            Source::Stdin
        } else {
            Source::File(p.to_path_buf())
        }
    }

    /// The name errors give it.
    pub fn name(&self) -> String {
        match self {
            Source::Stdin => "<stdin>".to_string(),
            Source::File(p) => p.display().to_string(),
        }
    }

    /// Opens it, decompressing gzip (recognised by its magic bytes, whatever the name).
    pub fn open(&self) -> Result<Stream, InputError> {
        let name = self.name();
        let io_err = |source| InputError::Io {
            file: name.clone(),
            source,
        };
        let file = match self {
            // stdin's own descriptor, not `io::stdin()`: that has a buffer of its own, which
            // would hide whether a read would block (see [`Stream::would_block`]).
            Source::Stdin => {
                use std::os::fd::AsFd;
                File::from(io::stdin().as_fd().try_clone_to_owned().map_err(io_err)?)
            }
            Source::File(p) => File::open(p).map_err(io_err)?,
        };
        let meta = file.metadata().map_err(io_err)?;
        if meta.is_dir() {
            return Err(InputError::Io {
                file: name,
                source: io::Error::new(io::ErrorKind::InvalidInput, "it is a directory"),
            });
        }
        let mut r = BufReader::with_capacity(1 << 16, file);
        let head = loop {
            match r.fill_buf() {
                Ok(b) => break b,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(io_err(e)),
            }
        };
        let inner = if head.starts_with(&[0x1f, 0x8b]) {
            Inner::Gzip(flate2::bufread::MultiGzDecoder::new(r))
        } else {
            Inner::Plain(r)
        };
        let plain_file = meta.is_file() && matches!(inner, Inner::Plain(_));
        Ok(Stream {
            inner,
            // A regular file never blocks; a pipe, FIFO or terminal may.
            pollable: !meta.is_file(),
            len: plain_file.then_some(meta.len()),
        })
    }
}

/// Whether reading on would have to wait for data that has not arrived (a pipe whose
/// writer is slow). Reading stops at such a point, so rows already read are solved and
/// written at once (live pipes); it never changes what is read.
pub trait WouldBlock {
    fn would_block(&self) -> bool;
    /// Whether it ever would (a pipe, FIFO or terminal may; a file never does).
    fn can_block(&self) -> bool;
}

impl WouldBlock for &[u8] {
    fn would_block(&self) -> bool {
        false
    }
    fn can_block(&self) -> bool {
        false
    }
}

enum Inner {
    Plain(BufReader<File>),
    Gzip(flate2::bufread::MultiGzDecoder<BufReader<File>>),
}

/// An opened input: a file or stdin, plain or gzip, with its own buffer.
pub struct Stream {
    inner: Inner,
    pollable: bool,
    len: Option<u64>,
}

impl Stream {
    /// Its length in bytes, when it is a plain (not compressed) regular file.
    pub fn file_len(&self) -> Option<u64> {
        self.len
    }

    fn buffered(&self) -> &BufReader<File> {
        match &self.inner {
            Inner::Plain(r) => r,
            Inner::Gzip(g) => g.get_ref(),
        }
    }
}

impl WouldBlock for Stream {
    fn would_block(&self) -> bool {
        use std::os::fd::AsRawFd;
        let r = self.buffered();
        if !self.pollable || !r.buffer().is_empty() {
            return false;
        }
        let mut fds = libc::pollfd {
            fd: r.get_ref().as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: poll(2) on one descriptor this stream owns, with a zero timeout.
        let n = unsafe { libc::poll(&mut fds, 1, 0) };
        // Readable, at its end (POLLHUP) or in error: a read returns at once.
        n == 0
    }
    fn can_block(&self) -> bool {
        self.pollable
    }
}

impl Read for Stream {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match &mut self.inner {
            Inner::Plain(r) => r.read(buf),
            // Its errors say that the file was read as gzip.
            Inner::Gzip(g) => g
                .read(buf)
                .map_err(|e| io::Error::new(e.kind(), format!("the gzip-compressed data is corrupt: {e}"))),
        }
    }
}

/// How a line scanned from the start of a record ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scanned {
    /// At a `\n` or `\r` after this many bytes, with no quote before.
    Line(usize),
    /// It has a quote: the csv parser reads it.
    Quote,
    /// The bytes given end first.
    Partial,
}

/// Where the fields of a record start in its bytes, and where one after the last would
/// start (the last one's end plus the gap between fields): field `k` is
/// `at[k]..at[k + 1] - gap`.
#[derive(Debug, Default)]
struct Starts {
    /// Room for them: longer than `len`, so that the line scan writes the delimiters of
    /// sixteen bytes without a check for each.
    at: Vec<usize>,
    len: usize,
}

impl Starts {
    fn clear(&mut self) {
        self.len = 0;
    }

    fn as_slice(&self) -> &[usize] {
        self.at.get(..self.len).unwrap_or_default()
    }

    /// Its number of fields.
    fn fields(&self) -> usize {
        self.len.saturating_sub(1)
    }

    /// At least `n` more places after the first `len`.
    #[inline]
    fn room(&mut self, n: usize) -> &mut [usize] {
        if self.at.len() < self.len + n {
            self.at.resize(2 * self.at.len() + n, 0);
        }
        &mut self.at[self.len..]
    }

    fn push(&mut self, start: usize) {
        self.room(1)[0] = start;
        self.len += 1;
    }

    /// Pushes `base + k` for each bit `k` set in `bits`.
    #[inline(always)]
    fn push_bits(&mut self, base: usize, mut bits: u64) {
        // Always there: `room` made the place.
        if let Some(room) = self.room(64).first_chunk_mut::<64>() {
            let mut n = 0;
            while bits != 0 {
                // At most 64 bits: the mask keeps the compiler from checking `n`.
                room[n & 63] = base + bits.trailing_zeros() as usize;
                n += 1;
                bits &= bits - 1;
            }
            self.len += n;
        }
    }
}

/// The bytes that may stop a line scan, `\n`, `\r` and `"`, are all below this one; few
/// others are (a space, control characters).
const STOP_BELOW: u8 = b'"' + 1;

/// Bit `k` set where byte `k` of `chunk` is `delimiter` (the first mask), and where it
/// is below [`STOP_BELOW`] (the second).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn chunk_masks(chunk: &[u8; 16], delimiter: u8) -> (u32, u32) {
    use std::arch::x86_64::*;
    // SAFETY: SSE2 is in every x86-64 CPU (the baseline target); `chunk` is 16 readable
    // bytes, and the unaligned load asks no alignment.
    unsafe {
        let v = _mm_loadu_si128(chunk.as_ptr().cast());
        let delims = _mm_cmpeq_epi8(v, _mm_set1_epi8(delimiter as i8));
        let low = _mm_cmpeq_epi8(_mm_min_epu8(v, _mm_set1_epi8((STOP_BELOW - 1) as i8)), v);
        (_mm_movemask_epi8(delims) as u32, _mm_movemask_epi8(low) as u32)
    }
}

/// Bit `k` set where byte `k` of `chunk` is `\n`, `\r` or `"`, which stop a line scan.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn chunk_stops(chunk: &[u8; 16]) -> u32 {
    use std::arch::x86_64::*;
    // SAFETY: as in `chunk_masks`.
    unsafe {
        let v = _mm_loadu_si128(chunk.as_ptr().cast());
        let eq = |b: u8| _mm_cmpeq_epi8(v, _mm_set1_epi8(b as i8));
        _mm_movemask_epi8(_mm_or_si128(_mm_or_si128(eq(b'\n'), eq(b'\r')), eq(b'"'))) as u32
    }
}

/// The bits of `chunk` where `is` holds.
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
fn bits_where(chunk: &[u8; 16], is: impl Fn(u8) -> bool) -> u32 {
    chunk.iter().enumerate().fold(0, |m, (k, &b)| m | u32::from(is(b)) << k)
}

/// [`chunk_masks`] a byte at a time: on other targets, and the reference of its test.
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
fn chunk_masks_bytewise(chunk: &[u8; 16], delimiter: u8) -> (u32, u32) {
    (
        bits_where(chunk, |b| b == delimiter),
        bits_where(chunk, |b| b < STOP_BELOW),
    )
}

/// [`chunk_stops`] a byte at a time.
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
fn chunk_stops_bytewise(chunk: &[u8; 16]) -> u32 {
    bits_where(chunk, |b| matches!(b, b'\n' | b'\r' | b'"'))
}

#[cfg(not(target_arch = "x86_64"))]
use {chunk_masks_bytewise as chunk_masks, chunk_stops_bytewise as chunk_stops};

/// The delimiters and the stops (`\n`, `\r`, `"`) of 64 bytes, a bit a byte.
#[inline(always)]
fn block_masks(block: &[u8; 64], delimiter: u8) -> (u64, u64) {
    let chunks = block.as_chunks::<16>().0;
    let (mut delims, mut low) = (0, 0);
    for (k, chunk) in chunks.iter().enumerate() {
        let (d, l) = chunk_masks(chunk, delimiter);
        delims |= u64::from(d) << (16 * k);
        low |= u64::from(l) << (16 * k);
    }
    // Most blocks of a line have no byte that may stop it; those that do are looked at
    // again for the ones that do.
    let mut stops = 0;
    if low != 0 {
        for (k, chunk) in chunks.iter().enumerate() {
            stops |= u64::from(chunk_stops(chunk)) << (16 * k);
        }
    }
    (delims, stops)
}

/// Scans `rest` for the end of its first line, a quote or the end of the bytes, whichever
/// comes first, and puts where each field before it starts into `starts` (0, then one
/// past each delimiter). All the delimiters and stops of many bytes are found at
/// once: fields are a few bytes long, so a search per field (memchr) costs more.
fn scan_line(rest: &[u8], delimiter: u8, starts: &mut Starts) -> Scanned {
    starts.clear();
    starts.push(0);
    let mut i = 0;
    // 64 bytes a step (a line of a log is about 100), the last few (the end of the input
    // read, not of each line) one at a time.
    while let Some(chunk) = rest.get(i..).and_then(<[u8]>::first_chunk::<64>) {
        let (delims, stops) = block_masks(chunk, delimiter);
        // The bits below the first stop (all of them without one).
        starts.push_bits(i + 1, delims & stops.wrapping_sub(1) & !stops);
        if stops != 0 {
            let k = stops.trailing_zeros() as usize;
            return if chunk[k] == b'"' {
                Scanned::Quote
            } else {
                Scanned::Line(i + k)
            };
        }
        i += 64;
    }
    for (k, &b) in rest[i..].iter().enumerate() {
        match b {
            b'\n' | b'\r' => return Scanned::Line(i + k),
            b'"' => return Scanned::Quote,
            _ if b == delimiter => starts.push(i + k + 1),
            _ => {}
        }
    }
    Scanned::Partial
}

/// A line or quoted field over [`MAX_LINE_BYTES`], found while reading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("line {line} is longer than {MAX_LINE_BYTES} bytes")]
struct TooLong {
    line: u64,
    quoted: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Quote {
    /// At the start of a field.
    FieldStart,
    /// Inside an unquoted field.
    Unquoted,
    /// Inside a quoted field.
    Quoted,
    /// A quote inside a quoted field: the end of it, or the first of a doubled quote.
    ClosingOrDoubled,
}

/// Counts lines and follows the quoting as the csv crate reads, over the bytes it is
/// given: those parsed, for the line of each record and the errors, and (for an input
/// that can block) those read, for where the last whole line read ends.
#[derive(Debug, Clone, PartialEq)]
struct LineCounter {
    delimiter: u8,
    offset: u64,
    line: u64,
    line_bytes: u64,
    at_line_start: bool,
    after_cr: bool,
    quote: Quote,
    /// The line a quoted field still open was opened on, and its length so far.
    quote_line: u64,
    quote_bytes: u64,
    /// Just past the end of the last line that had content (and was not inside quotes).
    last_line_end: u64,
    /// The line the first content (not a line end) since [`LineCounter::record_line`]
    /// was on.
    content_line: Option<u64>,
}

impl LineCounter {
    fn new(delimiter: u8) -> Self {
        LineCounter {
            delimiter,
            offset: 0,
            line: 1,
            line_bytes: 0,
            at_line_start: true,
            after_cr: false,
            quote: Quote::FieldStart,
            quote_line: 0,
            quote_bytes: 0,
            last_line_end: 0,
            content_line: None,
        }
    }

    /// The line of the first content scanned since the last call (of the record those
    /// bytes hold), or the line now when there was none.
    fn record_line(&mut self) -> u64 {
        self.content_line.take().unwrap_or(self.line)
    }

    /// Inside a quoted field: the line it was opened on.
    fn open_quote(&self) -> Option<u64> {
        (self.quote == Quote::Quoted).then_some(self.quote_line)
    }

    /// [`LineCounter::scan`] of blank lines, `line_ends` (`\n` and `\r` only), then a
    /// line with no quote and no line end, `content`, and its end `end` (if any, and only
    /// after content): what the fast path of [`CsvInput`] reads, counted without looking
    /// at each byte again.
    #[inline(always)]
    fn count_line(&mut self, line_ends: &[u8], content: &[u8], end: Option<u8>) -> Result<(), TooLong> {
        if self.quote == Quote::Quoted {
            self.scan(line_ends)?;
            self.scan(content)?;
            return end.map_or(Ok(()), |b| self.scan(&[b]));
        }
        for &b in line_ends {
            if !(b == b'\n' && self.after_cr) {
                if !self.at_line_start {
                    self.last_line_end = self.offset + 1;
                }
                self.new_line();
            }
            self.after_cr = b == b'\r';
            self.offset += 1;
            self.quote = Quote::FieldStart;
        }
        let Some(&last) = content.last() else {
            return Ok(());
        };
        if self.at_line_start {
            self.content_line.get_or_insert(self.line);
            self.at_line_start = false;
        }
        self.line_bytes += content.len() as u64;
        if self.line_bytes > MAX_LINE_BYTES {
            return Err(TooLong {
                line: self.line,
                quoted: false,
            });
        }
        self.after_cr = false;
        self.offset += content.len() as u64;
        self.quote = if last == self.delimiter {
            Quote::FieldStart
        } else {
            Quote::Unquoted
        };
        if let Some(b) = end {
            self.last_line_end = self.offset + 1;
            self.new_line();
            self.after_cr = b == b'\r';
            self.offset += 1;
            self.quote = Quote::FieldStart;
        }
        Ok(())
    }

    fn new_line(&mut self) {
        self.line += 1;
        self.line_bytes = 0;
        self.at_line_start = true;
    }

    fn scan(&mut self, bytes: &[u8]) -> Result<(), TooLong> {
        if self.quote != Quote::Quoted && memchr::memchr(b'"', bytes).is_none() {
            return self.scan_unquoted(bytes);
        }
        self.scan_bytes(bytes)
    }

    /// [`LineCounter::scan_bytes`] for bytes without a quote, outside a quoted field (the
    /// common case): line ends found with memchr, the rest skipped over.
    fn scan_unquoted(&mut self, bytes: &[u8]) -> Result<(), TooLong> {
        let mut pos = 0;
        while pos < bytes.len() {
            let end = memchr::memchr2(b'\n', b'\r', &bytes[pos..]).map(|i| pos + i);
            let content = end.unwrap_or(bytes.len()) - pos;
            if content > 0 {
                if self.at_line_start {
                    self.content_line.get_or_insert(self.line);
                    self.at_line_start = false;
                }
                self.line_bytes += content as u64;
                if self.line_bytes > MAX_LINE_BYTES {
                    return Err(TooLong {
                        line: self.line,
                        quoted: false,
                    });
                }
                self.after_cr = false;
            }
            let Some(e) = end else { break };
            let b = bytes[e];
            if !(b == b'\n' && self.after_cr) {
                if !self.at_line_start {
                    self.last_line_end = self.offset + e as u64 + 1;
                }
                self.new_line();
            }
            self.after_cr = b == b'\r';
            pos = e + 1;
        }
        if let Some(&last) = bytes.last() {
            // Without quotes the field state depends on the last byte alone.
            self.quote = if last == self.delimiter || last == b'\n' || last == b'\r' {
                Quote::FieldStart
            } else {
                Quote::Unquoted
            };
        }
        self.offset += bytes.len() as u64;
        Ok(())
    }

    fn scan_bytes(&mut self, bytes: &[u8]) -> Result<(), TooLong> {
        for &b in bytes {
            let is_cr = b == b'\r';
            match b {
                b'\n' if self.after_cr => {}
                b'\n' | b'\r' => {
                    if !self.at_line_start && self.quote != Quote::Quoted {
                        self.last_line_end = self.offset + 1;
                    }
                    self.new_line()
                }
                _ => {
                    if self.at_line_start {
                        self.content_line.get_or_insert(self.line);
                        self.at_line_start = false;
                    }
                    self.line_bytes += 1;
                    if self.line_bytes > MAX_LINE_BYTES {
                        return Err(TooLong {
                            line: self.line,
                            quoted: false,
                        });
                    }
                }
            }
            self.after_cr = is_cr;
            let end = b == b'\n' || b == b'\r';
            self.quote = match self.quote {
                Quote::FieldStart | Quote::Unquoted if b == self.delimiter || end => Quote::FieldStart,
                Quote::FieldStart if b == b'"' => {
                    self.quote_line = self.line;
                    self.quote_bytes = 0;
                    Quote::Quoted
                }
                Quote::FieldStart | Quote::Unquoted => Quote::Unquoted,
                Quote::Quoted if b == b'"' => Quote::ClosingOrDoubled,
                Quote::Quoted => Quote::Quoted,
                Quote::ClosingOrDoubled if b == b'"' => Quote::Quoted,
                Quote::ClosingOrDoubled if b == self.delimiter || end => Quote::FieldStart,
                Quote::ClosingOrDoubled => Quote::Unquoted,
            };
            if self.quote == Quote::Quoted {
                self.quote_bytes += 1;
                if self.quote_bytes > MAX_LINE_BYTES {
                    return Err(TooLong {
                        line: self.quote_line,
                        quoted: true,
                    });
                }
            }
            self.offset += 1;
        }
        Ok(())
    }
}

impl From<TooLong> for io::Error {
    fn from(e: TooLong) -> io::Error {
        io::Error::new(io::ErrorKind::InvalidData, e)
    }
}

/// Bytes read from the input at a time. At least the capacity of [`Stream`]'s own buffer,
/// so that its reads bypass that buffer and [`Stream::would_block`] sees what is pending.
const READ_BYTES: usize = 1 << 16;

/// The record last read: its fields, trimmed by [`CsvInput::field`], not here.
#[derive(Debug, Clone, Copy)]
pub struct Record<'a> {
    /// The record's bytes: the line itself (fields separated by one delimiter byte each)
    /// or, for a record with quotes, the unquoted fields one after another.
    data: &'a [u8],
    /// Where each field starts in `data`, and where one after the last would.
    starts: &'a [usize],
    /// Bytes between one field's end and the next one's start: 1 or 0.
    gap: usize,
}

impl<'a> Record<'a> {
    /// Its number of fields.
    pub fn len(&self) -> usize {
        self.starts.len().saturating_sub(1)
    }

    /// Whether it has no fields (only before the first record is read).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Field `k`, as read (quotes removed, spaces kept).
    #[inline]
    pub fn get(&self, k: usize) -> Option<&'a [u8]> {
        let (start, end) = self.span(k)?;
        self.data.get(start..end)
    }

    /// Where field `k` is in [`Record::bytes`].
    #[inline]
    fn span(&self, k: usize) -> Option<(usize, usize)> {
        let start = *self.starts.get(k)?;
        let next = *self.starts.get(k + 1)?;
        Some((start, next.wrapping_sub(self.gap)))
    }

    /// The eight bytes from the start of field `k`, and its length, when as many follow
    /// its start (the rest of its line or of the input read): what [`crate::log`] parses
    /// counts from, eight digits at once.
    #[inline]
    pub fn word(&self, k: usize) -> Option<([u8; 8], usize)> {
        self.words::<1>(k).map(|[w]| w)
    }

    /// [`Record::word`] of the `N` fields from `first` on.
    #[inline(always)]
    pub fn words<const N: usize>(&self, first: usize) -> Option<[([u8; 8], usize); N]> {
        let starts = self.starts.get(first..)?.get(..=N)?;
        // The last start that has eight bytes after it.
        let last = self.data.len().checked_sub(8)?;
        let mut out = [([0; 8], 0); N];
        for (w, pair) in out.iter_mut().zip(starts.windows(2)) {
            let start = pair[0];
            if start > last {
                return None;
            }
            let bytes = self.data.get(start..start + 8)?.first_chunk::<8>()?;
            *w = (*bytes, pair[1].wrapping_sub(self.gap).wrapping_sub(pair[0]));
        }
        Some(out)
    }

    /// Its fields in order.
    pub fn iter(&self) -> impl Iterator<Item = &'a [u8]> + '_ {
        (0..self.len()).map(|k| self.get(k).unwrap_or_default())
    }
}

/// Where the fields of the record last read are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Held {
    /// In the input buffer, from this index (a line without quotes: no copy).
    Line(usize),
    /// Unquoted by the csv parser into the record's own buffer.
    Parsed,
}

/// A CSV table being read, a record at a time.
///
/// Reads as the csv crate reads with a flexible record length: `"` quotes (doubled inside
/// a quoted field), `\n`, `\r\n` and `\r` end records, blank lines are skipped. A line
/// without a quote (the common case) is split where it lies in the buffer; any other is
/// handed to `csv_core`, the csv crate's own parser, so both give the same fields.
pub struct CsvInput<R: Read> {
    file: String,
    src: R,
    /// The lines of the bytes parsed.
    lines: LineCounter,
    /// The lines of the bytes read, once [`CsvInput::would_block`] asks where the last
    /// whole line read ends.
    ahead: Option<LineCounter>,
    /// A read gave no bytes.
    at_eof: bool,
    core: csv_core::Reader,
    delimiter: u8,
    /// Input read but not yet parsed: `buf[pos..end]`.
    buf: Box<[u8]>,
    pos: usize,
    end: usize,
    /// Input bytes before `buf[0]`.
    base: u64,
    /// No record is left (the end was reached, or reading failed).
    done: bool,
    /// The first record goes through `csv_core` (which strips a byte-order mark there).
    started: bool,
    /// Lines without quotes may be split here (not with a delimiter that quotes or ends lines).
    fast: bool,
    held: Held,
    /// The fields of a record parsed by `csv_core`.
    parsed: Vec<u8>,
    starts: Starts,
    line: u64,
}

/// A table's header: its column names and the line it is on.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    pub names: Vec<String>,
    pub line: u64,
}

impl<R: Read + WouldBlock> CsvInput<R> {
    /// Whether the next record would have to wait for input: no whole line is buffered
    /// and the input has no data ready.
    pub fn would_block(&mut self) -> bool {
        let parsed = self.bytes_read();
        let ahead = match &mut self.ahead {
            Some(ahead) => ahead,
            None => {
                // The bytes read are those parsed and those buffered after them.
                let mut ahead = self.lines.clone();
                // A line too long is an error when it is parsed; here it only counts.
                let _ = ahead.scan(&self.buf[self.pos..self.end]);
                self.ahead.insert(ahead)
            }
        };
        ahead.last_line_end <= parsed && self.src.would_block()
    }

    /// Whether [`CsvInput::would_block`] can ever be true.
    pub fn can_block(&self) -> bool {
        self.src.can_block()
    }
}

impl CsvInput<Stream> {
    /// Opens a source for reading as CSV.
    pub fn open(source: &Source, delimiter: u8) -> Result<Self, InputError> {
        Ok(CsvInput::new(source.open()?, source.name(), delimiter))
    }
}

impl<R: Read> CsvInput<R> {
    /// Reads `reader` as CSV with `delimiter`; `file` names it in errors. Fields are
    /// trimmed; rows may have any length (the caller checks, naming line and column).
    pub fn new(reader: R, file: String, delimiter: u8) -> CsvInput<R> {
        CsvInput {
            file,
            src: reader,
            lines: LineCounter::new(delimiter),
            ahead: None,
            at_eof: false,
            core: csv_core::ReaderBuilder::new().delimiter(delimiter).build(),
            delimiter,
            buf: vec![0; 2 * READ_BYTES].into_boxed_slice(),
            pos: 0,
            end: 0,
            base: 0,
            done: false,
            started: false,
            fast: !matches!(delimiter, b'"' | b'\n' | b'\r'),
            held: Held::Parsed,
            parsed: Vec::new(),
            starts: Starts::default(),
            line: 0,
        }
    }

    /// The file's name as errors give it.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The input being read.
    pub fn input(&self) -> &R {
        &self.src
    }

    /// Bytes parsed so far.
    pub fn bytes_read(&mut self) -> u64 {
        self.base + self.pos as u64
    }

    /// The record last read.
    pub fn record(&self) -> Record<'_> {
        match self.held {
            Held::Line(start) => Record {
                data: self.buf.get(start..self.end).unwrap_or_default(),
                starts: self.starts.as_slice(),
                gap: 1,
            },
            Held::Parsed => Record {
                data: &self.parsed,
                starts: self.starts.as_slice(),
                gap: 0,
            },
        }
    }

    /// The line (1-based) the record last read starts on.
    pub fn line(&self) -> u64 {
        self.line
    }

    /// Reads the next record; false at the end. Errors name the file and line.
    pub fn next_record(&mut self) -> Result<bool, InputError> {
        if self.done {
            return Ok(false);
        }
        let got = match self.read_record() {
            Ok(got) => got,
            Err(source) => {
                self.done = true;
                return Err(match source.get_ref().and_then(|s| s.downcast_ref::<TooLong>()) {
                    Some(t) if t.quoted => InputError::QuotedFieldTooLong {
                        file: self.file.clone(),
                        line: t.line,
                        limit: MAX_LINE_BYTES,
                    },
                    Some(t) => InputError::LineTooLong {
                        file: self.file.clone(),
                        line: t.line,
                        limit: MAX_LINE_BYTES,
                    },
                    None => InputError::Io {
                        file: self.file.clone(),
                        source,
                    },
                });
            }
        };
        if got {
            self.line = self.lines.record_line();
        } else {
            self.done = true;
        }
        // At the end of the input inside a quoted field: the line it was opened on.
        if let Some(line) = self.at_eof.then(|| self.lines.open_quote()).flatten() {
            return Err(InputError::UnclosedQuote {
                file: self.file.clone(),
                line,
                column: self.starts.fields().max(1),
            });
        }
        Ok(got)
    }

    /// Reads more input after `buf[end]`, first moving what is unparsed to the front
    /// when there is not room for a whole read. Returns the bytes read (0 at the end).
    fn fill(&mut self) -> io::Result<usize> {
        if self.buf.len() - self.end < READ_BYTES {
            self.buf.copy_within(self.pos..self.end, 0);
            self.base += self.pos as u64;
            self.end -= self.pos;
            self.pos = 0;
        }
        let n = self.src.read(&mut self.buf[self.end..])?;
        self.at_eof = n == 0;
        if let Some(ahead) = &mut self.ahead {
            // A line too long is an error when it is parsed; here it only counts.
            let _ = ahead.scan(&self.buf[self.end..self.end + n]);
        }
        self.end += n;
        Ok(n)
    }

    /// The next record into `held` and `ends`; false at the end of the input.
    fn read_record(&mut self) -> io::Result<bool> {
        if !self.started || !self.fast {
            self.started = true;
            return self.read_quoted();
        }
        loop {
            // Blank lines, and the `\n` of a `\r\n`, come before the record.
            let rest = &self.buf[self.pos..self.end];
            let skip = rest
                .iter()
                .position(|&b| b != b'\n' && b != b'\r')
                .unwrap_or(rest.len());
            if skip > 0 {
                self.lines.count_line(&rest[..skip], &[], None)?;
                self.pos += skip;
            }
            let rest = &self.buf[self.pos..self.end];
            if rest.is_empty() {
                if self.fill()? == 0 {
                    return self.read_quoted();
                }
                continue;
            }
            let len = match scan_line(rest, self.delimiter, &mut self.starts) {
                Scanned::Line(len) => len,
                Scanned::Quote => return self.read_quoted(),
                Scanned::Partial => {
                    // A partial line: read on (it may have a quote further on), unless
                    // it fills the buffer; at the end of the input it is the last record.
                    if self.pos == 0 && self.end == self.buf.len() {
                        return self.read_quoted();
                    }
                    if self.fill()? == 0 {
                        self.lines.count_line(&[], &self.buf[self.pos..self.end], None)?;
                        self.starts.push(self.end - self.pos + 1);
                        self.held = Held::Line(self.pos);
                        self.pos = self.end;
                        return Ok(true);
                    }
                    continue;
                }
            };
            let (line, end) = rest.split_at(len);
            self.lines.count_line(&[], line, end.first().copied())?;
            self.starts.push(len + 1);
            self.held = Held::Line(self.pos);
            // Past its terminator (a `\n` after a `\r` is skipped with the blank lines).
            self.pos += len + 1;
            return Ok(true);
        }
    }

    /// The next record through `csv_core`, reading as it needs (as the csv crate does).
    fn read_quoted(&mut self) -> io::Result<bool> {
        use csv_core::ReadRecordResult;
        self.held = Held::Parsed;
        self.parsed.clear();
        // csv_core writes the ends of the fields, which are where the next ones start
        // (no gap), after the first one's start.
        self.starts.clear();
        self.starts.push(0);
        let (mut out_len, mut ends_len) = (0, 0);
        loop {
            if self.pos == self.end {
                // Everything buffered is parsed: the whole buffer is free for a read.
                self.base += self.pos as u64;
                self.pos = 0;
                self.end = 0;
                self.fill()?;
            }
            if self.parsed.len() < out_len + 1024 {
                self.parsed.resize((out_len + 1024).max(2 * self.parsed.len()), 0);
            }
            let ends = &mut self.starts.room(ends_len + 64)[ends_len..];
            let (res, nin, nout, nend) =
                self.core
                    .read_record(&self.buf[self.pos..self.end], &mut self.parsed[out_len..], ends);
            self.lines.scan(&self.buf[self.pos..self.pos + nin])?;
            self.pos += nin;
            out_len += nout;
            ends_len += nend;
            match res {
                ReadRecordResult::InputEmpty | ReadRecordResult::OutputFull | ReadRecordResult::OutputEndsFull => {}
                ReadRecordResult::Record => {
                    self.parsed.truncate(out_len);
                    self.starts.len += ends_len;
                    return Ok(true);
                }
                ReadRecordResult::End => {
                    self.parsed.clear();
                    self.starts.clear();
                    return Ok(false);
                }
            }
        }
    }

    /// Reads the header: the first non-blank line. `expected` describes the columns for
    /// the message when the input is empty.
    pub fn header(&mut self, expected: impl FnOnce() -> String) -> Result<Header, InputError> {
        if !self.next_record()? {
            return Err(InputError::Empty {
                file: self.file.clone(),
                expected: expected(),
            });
        }
        let mut names: Vec<String> = (0..self.starts.fields()).map(|k| self.field_text(k)).collect();
        if let Some(first) = names.first_mut() {
            // A byte-order mark from a spreadsheet export is not part of the name.
            *first = first.trim_start_matches('\u{feff}').trim().to_string();
        }
        Ok(Header { names, line: self.line })
    }

    /// The record last read has from `min` to `max` fields (`names`: the header's, for
    /// the message); else an error naming its line and the first missing or extra column.
    #[inline]
    pub fn check_width(&self, names: &[String], min: usize, max: usize) -> Result<(), InputError> {
        let n = self.starts.fields();
        if (min..=max).contains(&n) {
            return Ok(());
        }
        self.width_error(names, n, min, max)
    }

    /// The error of a record whose `n` fields are not from `min` to `max`.
    #[cold]
    fn width_error(&self, names: &[String], n: usize, min: usize, max: usize) -> Result<(), InputError> {
        let line = self.line;
        if n < min {
            return Err(InputError::ShortRow {
                file: self.file.clone(),
                line,
                column: n + 1,
                name: names.get(n).cloned().unwrap_or_default(),
                found: n,
                expected: min,
            });
        }
        if n > max {
            return Err(InputError::LongRow {
                file: self.file.clone(),
                line,
                column: max + 1,
                found: n,
                expected: max,
            });
        }
        Ok(())
    }

    /// A field of the current record, without the spaces around it (empty if the record
    /// has no such field).
    pub fn field(&self, col: usize) -> &[u8] {
        self.record().get(col).unwrap_or_default().trim_ascii()
    }

    /// A field of the current record as text, for messages.
    pub fn field_text(&self, col: usize) -> String {
        String::from_utf8_lossy(self.field(col)).into_owned()
    }
}

/// A quantity a column holds, by its unit suffix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// `_m` (metres) or `_mm`.
    Length,
    /// `_deg` or `_rad` (radians).
    Angle,
}

impl Quantity {
    /// The suffixes accepted and each one's factor to SI.
    fn units(self) -> [(&'static str, f64); 2] {
        match self {
            Quantity::Length => [("_m", 1.0), ("_mm", 1e-3)],
            Quantity::Angle => [("_deg", std::f64::consts::PI / 180.0), ("_rad", 1.0)],
        }
    }
}

impl Header {
    /// The columns `bases` + a unit suffix of `q` (e.g. `theta1` → `theta1_deg` or
    /// `theta1_rad`): each one's index and factor to SI units. An error names those missing.
    pub fn require_quantities(&self, file: &str, bases: &[&str], q: Quantity) -> Result<Vec<(usize, f64)>, InputError> {
        let mut found = Vec::with_capacity(bases.len());
        let mut missing = Vec::new();
        for b in bases {
            let mut hit = None;
            for (suffix, factor) in q.units() {
                if let Some(i) = self.find(file, &format!("{b}{suffix}"))? {
                    hit = Some((i, factor));
                    break;
                }
            }
            match hit {
                Some(h) => found.push(h),
                None => missing.push(format!("{b}{}", q.units()[0].0)),
            }
        }
        if missing.is_empty() {
            return Ok(found);
        }
        Err(InputError::MissingColumns {
            file: file.to_string(),
            line: self.line,
            columns: missing,
            hint: String::new(),
        })
    }

    /// The column named `want`; an error when it appears twice.
    pub fn find(&self, file: &str, want: &str) -> Result<Option<usize>, InputError> {
        let mut hits = self
            .names
            .iter()
            .enumerate()
            .filter(|(_, n)| *n == want)
            .map(|(k, _)| k);
        let first = hits.next();
        if let (Some(a), Some(b)) = (first, hits.next()) {
            return Err(InputError::DuplicateColumn {
                file: file.to_string(),
                line: self.line,
                name: want.to_string(),
                first: a + 1,
                second: b + 1,
            });
        }
        Ok(first)
    }

    /// No column name appears twice.
    pub fn unique(&self, file: &str) -> Result<(), InputError> {
        for name in &self.names {
            self.find(file, name)?;
        }
        Ok(())
    }

    /// The columns named `wants`, in order; an error naming every missing one (with a hint
    /// when the header looks split by another delimiter).
    pub fn require(&self, file: &str, wants: &[&str], delimiter: u8) -> Result<Vec<usize>, InputError> {
        let mut found = Vec::with_capacity(wants.len());
        let mut missing = Vec::new();
        for w in wants {
            match self.find(file, w)? {
                Some(i) => found.push(i),
                None => missing.push(w.to_string()),
            }
        }
        if missing.is_empty() {
            return Ok(found);
        }
        Err(InputError::MissingColumns {
            file: file.to_string(),
            line: self.line,
            columns: missing,
            hint: self.delimiter_hint(delimiter),
        })
    }

    /// A header read as one column that holds another likely delimiter.
    fn delimiter_hint(&self, delimiter: u8) -> String {
        let [only] = self.names.as_slice() else {
            return String::new();
        };
        for (d, name) in [(b';', "';'"), (b'\t', "a tab"), (b',', "','"), (b'|', "'|'")] {
            if d != delimiter && only.as_bytes().contains(&d) {
                return format!(
                    " (the header is one column holding {name}: the file seems {name}-separated, not {:?}; set the delimiter)",
                    char::from(delimiter)
                );
            }
        }
        String::new()
    }
}

/// A finite decimal number (no NaN, no infinity).
#[inline]
pub fn parse_finite(field: &[u8]) -> Option<f64> {
    if let Some(x) = parse_short_decimal(field) {
        return Some(x);
    }
    let s = std::str::from_utf8(field).ok()?;
    // Rust's parser accepts "nan", "inf" and "infinity": never data here.
    let x: f64 = s.parse().ok()?;
    x.is_finite().then_some(x)
}

/// The number eight bytes less '0' each write, most significant first, if they are all
/// digits (0 to 9): pairs, fours, then all eight combined at once (the SWAR method of
/// simdjson and fast_float).
#[inline]
fn eight_digits(v: u64) -> Option<u64> {
    // A byte over 9 has its high bit set, or gets it with 0x76 added.
    if (v.wrapping_add(0x7676_7676_7676_7676) | v) & 0x8080_8080_8080_8080 != 0 {
        return None;
    }
    let v = v.wrapping_mul(10).wrapping_add(v >> 8);
    let lo = (v & 0x0000_00ff_0000_00ff).wrapping_mul(100 + (1_000_000 << 32));
    let hi = ((v >> 16) & 0x0000_00ff_0000_00ff).wrapping_mul(1 + (10_000 << 32));
    Some(lo.wrapping_add(hi) >> 32)
}

/// The digits of `digits` (8 to 17 bytes: up to 8 digits, a point and up to 8 more, or 8
/// digits) as one integer and how many follow the point, a word at a time: those before
/// the point from the first eight bytes, those after it from the last eight. `None` for
/// any other shape.
#[inline]
fn decimal_words(digits: &[u8]) -> Option<(u64, usize)> {
    const ZEROS: u64 = 0x3030_3030_3030_3030;
    let first = u64::from_le_bytes(*digits.first_chunk::<8>()?);
    // 0x80 in the first byte that is a point (exact up to it).
    let x = first ^ 0x2e2e_2e2e_2e2e_2e2e;
    let points = x.wrapping_sub(0x0101_0101_0101_0101) & !x & 0x8080_8080_8080_8080;
    let point = match points {
        0 if digits.len() == 8 => return eight_digits(first.wrapping_sub(ZEROS)).map(|m| (m, 0)),
        0 if digits.get(8) == Some(&b'.') => 8,
        0 => return None,
        _ => points.trailing_zeros() as usize / 8,
    };
    let decimals = digits.len() - point - 1;
    if decimals > 8 {
        return None;
    }
    // The digits before the point moved up, zeros below them (a byte that is not a digit
    // borrows only from those after it, which are shifted out); both shifts are by
    // 32 - 4 k bits, so that none (an empty part) gives zero.
    let half = |k: usize| 32u32.wrapping_sub(k as u32 * 4);
    let int = first
        .wrapping_sub(ZEROS)
        .wrapping_shl(half(point))
        .wrapping_shl(half(point));
    // Those after it are the last bytes; the ones below them become '0' first.
    let last = u64::from_le_bytes(*digits.last_chunk::<8>()?);
    let keep = u64::MAX.wrapping_shl(half(decimals)).wrapping_shl(half(decimals));
    let frac = ((last & keep) | (ZEROS & !keep)).wrapping_sub(ZEROS);
    const SCALE: [u64; 9] = [1, 10, 100, 1000, 10_000, 100_000, 1_000_000, 10_000_000, 100_000_000];
    Some((eight_digits(int)? * SCALE[decimals] + eight_digits(frac)?, decimals))
}

/// 10^k, exact in an f64 for k ≤ 22.
const EXACT_POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20,
    1e21, 1e22,
];

/// `[+-]digits[.digits]` in at most 19 bytes (so m cannot overflow) whose value is below 2^53 and at most 22
/// of them after the point (what a log holds): the digits as an integer m, exact in an
/// f64, divided by 10^k, also exact, is one correctly rounded operation, so the result
/// is `f64::from_str`'s (Clinger's fast path). `None` for anything else.
#[inline]
fn parse_short_decimal(field: &[u8]) -> Option<f64> {
    let (negative, digits) = match field.split_first() {
        Some((b'-', rest)) => (true, rest),
        Some((b'+', rest)) => (false, rest),
        _ => (false, field),
    };
    if digits.is_empty() || digits.len() > 19 {
        return None;
    }
    if let Some((m, decimals)) = decimal_words(digits).filter(|&(m, _)| m <= 1 << 53) {
        let x = m as f64 / *EXACT_POW10.get(decimals)?;
        return Some(if negative { -x } else { x });
    }
    let mut m: u64 = 0;
    let mut point = None;
    for (k, &b) in digits.iter().enumerate() {
        let d = b.wrapping_sub(b'0');
        if d < 10 {
            m = m * 10 + u64::from(d);
        } else if b == b'.' && point.is_none() {
            point = Some(k);
        } else {
            return None;
        }
    }
    let count = digits.len() - usize::from(point.is_some());
    let decimals = point.map_or(0, |p| digits.len() - 1 - p);
    if count == 0 || m > 1 << 53 {
        return None;
    }
    let x = m as f64 / *EXACT_POW10.get(decimals)?;
    Some(if negative { -x } else { x })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(text: &[u8]) -> Result<Vec<(u64, Vec<String>)>, InputError> {
        let mut c = CsvInput::new(text, "t.csv".into(), b',');
        let mut out = Vec::new();
        while c.next_record()? {
            out.push((
                c.line(),
                c.record().iter().map(|f| String::from_utf8_lossy(f).into()).collect(),
            ));
        }
        Ok(out)
    }

    /// A reader that hands its bytes on in pieces of the given sizes, in turn.
    struct Pieces {
        bytes: Vec<u8>,
        at: usize,
        sizes: Vec<usize>,
        turn: usize,
    }

    impl Read for Pieces {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            let size = self.sizes[self.turn % self.sizes.len()];
            self.turn += 1;
            let n = size.min(buf.len()).min(self.bytes.len() - self.at);
            buf[..n].copy_from_slice(&self.bytes[self.at..self.at + n]);
            self.at += n;
            Ok(n)
        }
    }

    /// What reading a table gives, a record at a time: its line, fields and the bytes
    /// parsed after it; or the error, as text.
    type Reads = Vec<Result<Option<(u64, Vec<Vec<u8>>, u64)>, String>>;

    /// The table read by [`CsvInput`].
    fn read_all(bytes: &[u8], sizes: &[usize], delimiter: u8) -> Reads {
        let r = Pieces {
            bytes: bytes.to_vec(),
            at: 0,
            sizes: sizes.to_vec(),
            turn: 0,
        };
        let mut c = CsvInput::new(r, "t".into(), delimiter);
        let mut out = Vec::new();
        loop {
            match c.next_record() {
                Ok(true) => {
                    let fields = c.record().iter().map(<[u8]>::to_vec).collect();
                    out.push(Ok(Some((c.line(), fields, c.bytes_read()))));
                }
                Ok(false) => {
                    out.push(Ok(None));
                    return out;
                }
                Err(e) => {
                    out.push(Err(e.to_string()));
                    return out;
                }
            }
        }
    }

    /// The reader of the reference: [`LineCounter`] over each piece as it is read, as
    /// [`CsvInput`] once counted lines (for its errors and an unclosed quote at the end).
    struct Counted<R> {
        inner: R,
        lines: LineCounter,
        at_eof: bool,
    }

    impl<R: Read> Read for Counted<R> {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            let n = self.inner.read(buf)?;
            self.at_eof |= n == 0;
            self.lines.scan(&buf[..n])?;
            Ok(n)
        }
    }

    /// The line of the first byte from `at` on that does not end a line, as an editor
    /// counts them (`\r\n` one end), or the line after the last end if there is none.
    fn line_of_content_from(bytes: &[u8], at: usize) -> u64 {
        let first = (at..bytes.len())
            .find(|&k| !matches!(bytes[k], b'\n' | b'\r'))
            .unwrap_or(bytes.len());
        let ends = (0..first)
            .filter(|&k| bytes[k] == b'\r' || (bytes[k] == b'\n' && (k == 0 || bytes[k - 1] != b'\r')))
            .count();
        1 + ends as u64
    }

    /// The same table read as [`CsvInput`] read it before it split lines itself: the csv
    /// crate's reader, lines counted from the whole text: the reference.
    fn read_all_with_the_csv_crate(bytes: &[u8], sizes: &[usize], delimiter: u8) -> Reads {
        let r = Pieces {
            bytes: bytes.to_vec(),
            at: 0,
            sizes: sizes.to_vec(),
            turn: 0,
        };
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .delimiter(delimiter)
            .buffer_capacity(1 << 16)
            .from_reader(Counted {
                inner: r,
                lines: LineCounter::new(delimiter),
                at_eof: false,
            });
        let mut record = csv::ByteRecord::new();
        let mut out = Vec::new();
        loop {
            let got = match rdr.read_byte_record(&mut record) {
                Ok(got) => got,
                Err(e) => {
                    out.push(Err(format!("{e}")));
                    return out;
                }
            };
            let line = got.then(|| line_of_content_from(bytes, record.position().map_or(0, |p| p.byte()) as usize));
            let counted = rdr.get_ref();
            if let Some(line) = counted.at_eof.then(|| counted.lines.open_quote()).flatten() {
                let e = InputError::UnclosedQuote {
                    file: "t".into(),
                    line,
                    column: record.len().max(1),
                };
                out.push(Err(e.to_string()));
                return out;
            }
            match line {
                Some(line) => {
                    let fields = record.iter().map(<[u8]>::to_vec).collect();
                    out.push(Ok(Some((line, fields, rdr.position().byte()))));
                }
                None => {
                    out.push(Ok(None));
                    return out;
                }
            }
        }
    }

    #[test]
    fn records_lines_and_errors_are_the_csv_crates() {
        use proptest::prelude::*;
        let alphabet = prop::sample::select(vec![
            b'a', b'1', b'.', b',', b',', b',', b';', b'\n', b'\n', b'\r', b'"', b' ', 0xef, 0xbb, 0xbf,
        ]);
        let strategy = (
            prop::collection::vec(alphabet, 0..300),
            prop::collection::vec(1usize..70, 1..6),
            prop::sample::select(vec![b',', b';']),
            any::<bool>(),
        );
        proptest!(ProptestConfig::with_cases(5000), |((mut bytes, sizes, delimiter, bom) in strategy)| {
            if bom {
                bytes.splice(0..0, [0xef, 0xbb, 0xbf]);
            }
            let ours = read_all(&bytes, &sizes, delimiter);
            let reference = read_all_with_the_csv_crate(&bytes, &sizes, delimiter);
            prop_assert_eq!(ours, reference, "{:?}", String::from_utf8_lossy(&bytes));
        });
    }

    #[test]
    fn lines_are_scanned_as_byte_by_byte() {
        use proptest::prelude::*;
        // Any bytes, but mostly those that matter, so that chunks hold several; and lines
        // of delimiters only, sixteen to a chunk.
        let byte = prop_oneof![any::<u8>(), prop::sample::select(vec![b',', b'\n', b'\r', b'"', b'a'])];
        let bytes = prop_oneof![
            prop::collection::vec(byte, 0..200),
            (0usize..200, prop::sample::select(vec![&b""[..], b"\n", b"\""])).prop_map(|(n, end)| {
                let mut v = vec![b','; n];
                v.extend_from_slice(end);
                v
            }),
        ];
        proptest!(ProptestConfig::with_cases(5000), |(bytes in bytes)| {
            let mut starts = Starts::default();
            starts.push(99);
            let got = scan_line(&bytes, b',', &mut starts);
            let stop = bytes.iter().position(|&b| matches!(b, b'\n' | b'\r' | b'"'));
            let want = match stop {
                Some(k) if bytes[k] == b'"' => Scanned::Quote,
                Some(k) => Scanned::Line(k),
                None => Scanned::Partial,
            };
            let before = &bytes[..stop.unwrap_or(bytes.len())];
            let want_starts: Vec<usize> =
                std::iter::once(0).chain((0..before.len()).filter(|&k| before[k] == b',').map(|k| k + 1)).collect();
            prop_assert_eq!(got, want);
            prop_assert_eq!(starts.as_slice(), &want_starts[..]);
        });
    }

    #[test]
    fn chunk_masks_are_those_found_a_byte_at_a_time() {
        use proptest::prelude::*;
        let byte = prop_oneof![
            any::<u8>(),
            prop::sample::select(vec![b',', b';', b'\n', b'\r', b'"', b' ', b'#', b'!'])
        ];
        proptest!(ProptestConfig::with_cases(5000), |(chunk in prop::array::uniform16(byte), delimiter in prop_oneof![Just(b','), Just(b';'), any::<u8>()])| {
            let at = |pred: &dyn Fn(u8) -> bool| (0..16).filter(|&k| pred(chunk[k])).fold(0u32, |m, k| m | 1 << k);
            let want = (at(&|b| b == delimiter), at(&|b| b <= b'"'));
            prop_assert_eq!(chunk_masks(&chunk, delimiter), want);
            prop_assert_eq!(chunk_masks_bytewise(&chunk, delimiter), want);
            let stops = at(&|b| matches!(b, b'\n' | b'\r' | b'"'));
            prop_assert_eq!(chunk_stops(&chunk), stops);
            prop_assert_eq!(chunk_stops_bytewise(&chunk), stops);
        });
    }

    #[test]
    fn long_lines_and_long_quoted_fields_are_read_whole() {
        // Lines longer than the buffer, with and without quotes, and a quoted field across
        // many lines, read in pieces of every size.
        let mut text = b"a,b\n".to_vec();
        text.extend(std::iter::repeat_n(b'x', 3 * READ_BYTES + 7));
        text.extend_from_slice(b",y\r\n\"");
        text.extend(std::iter::repeat_n(b"q\n".as_slice(), READ_BYTES).flatten());
        text.extend_from_slice(b"\",z\n1,2");
        for sizes in [vec![1 << 16], vec![1000, 70_000], vec![1 << 20], vec![3]] {
            let ours = read_all(&text, &sizes, b',');
            assert_eq!(ours, read_all_with_the_csv_crate(&text, &sizes, b','), "{sizes:?}");
            assert_eq!(ours.len(), 5, "{sizes:?}");
        }
    }

    #[test]
    fn decimals_parse_to_the_bits_std_gives() {
        use proptest::prelude::*;
        // Decimal strings of every shape near the fast path's limits (19 bytes, 2^53,
        // 22 decimals) and beyond, plus anything from a small alphabet.
        let digits = |n| prop::collection::vec(prop::sample::select(b"0123456789".to_vec()), 0..n);
        let decimal = (
            prop::sample::select(vec![&b""[..], b"-", b"+"]),
            digits(24),
            prop::option::of(digits(26)),
        )
            .prop_map(|(sign, int, frac)| {
                let mut s = sign.to_vec();
                s.extend(int);
                if let Some(f) = frac {
                    s.push(b'.');
                    s.extend(f);
                }
                s
            });
        let noise = prop::collection::vec(prop::sample::select(b"0123456789.-+eEinfa ".to_vec()), 0..12);
        let near_2_53 = (0u64..4000, 0usize..23).prop_map(|(d, k)| {
            let mut s = ((1u64 << 53) - 2000 + d).to_string().into_bytes();
            s.insert(s.len() - k.min(s.len()), b'.');
            s
        });
        proptest!(ProptestConfig::with_cases(20_000), |(field in prop_oneof![decimal, noise, near_2_53])| {
            let std = std::str::from_utf8(&field).ok().and_then(|s| s.parse::<f64>().ok()).filter(|x| x.is_finite());
            prop_assert_eq!(parse_finite(&field).map(f64::to_bits), std.map(f64::to_bits), "{}", String::from_utf8_lossy(&field));
        });
    }

    #[test]
    fn every_line_ending_ends_a_line_and_blank_lines_count() {
        for (text, want) in [
            (&b"a\nb\n\nc\n"[..], vec![1, 2, 4]),
            (b"a\r\nb\r\n\r\nc", vec![1, 2, 4]),
            (b"a\rb\r\rc\r", vec![1, 2, 4]),
            (b"\n\na\rb", vec![3, 4]),
        ] {
            let got: Vec<u64> = lines(text).unwrap().iter().map(|(l, _)| *l).collect();
            assert_eq!(got, want, "{:?}", String::from_utf8_lossy(text));
        }
    }

    #[test]
    fn the_fast_scan_agrees_with_the_byte_by_byte_one() {
        use proptest::prelude::*;
        let alphabet = prop::sample::select(vec![b'a', b'1', b',', b';', b'\n', b'\r', b'"', b' ']);
        let strategy = (
            prop::collection::vec(alphabet, 0..200),
            prop::collection::vec(1usize..40, 1..10),
        );
        proptest!(ProptestConfig::with_cases(2000), |((bytes, cuts) in strategy)| {
            let mut fast = LineCounter::new(b',');
            let mut slow = LineCounter::new(b',');
            let mut pos = 0;
            for c in cuts.iter().cycle() {
                if pos >= bytes.len() {
                    break;
                }
                let end = (pos + c).min(bytes.len());
                fast.scan(&bytes[pos..end]).unwrap();
                slow.scan_bytes(&bytes[pos..end]).unwrap();
                pos = end;
            }
            prop_assert_eq!(fast, slow);
        });
    }

    #[test]
    fn a_line_counted_at_once_is_the_line_scanned() {
        use proptest::prelude::*;
        // Any bytes first (so that it may be inside quotes), then blank lines, a line with
        // neither quotes nor line ends, and its end.
        let any = prop::collection::vec(prop::sample::select(b"a1,;\n\r\" ".to_vec()), 0..30);
        let ends = prop::collection::vec(prop::sample::select(b"\n\r".to_vec()), 0..4);
        let content = prop::collection::vec(prop::sample::select(b"a1,; ".to_vec()), 0..20);
        let end = prop::option::of(prop::sample::select(b"\n\r".to_vec()));
        proptest!(ProptestConfig::with_cases(5000), |(before in any, ends in ends, content in content, end in end)| {
            let end = end.filter(|_| !content.is_empty());
            let mut counted = LineCounter::new(b',');
            counted.scan(&before).unwrap();
            let mut scanned = counted.clone();
            counted.count_line(&ends, &content, end).unwrap();
            scanned.scan(&ends).unwrap();
            scanned.scan(&content).unwrap();
            scanned.scan(end.as_slice()).unwrap();
            prop_assert_eq!(counted, scanned);
        });
    }

    #[test]
    fn a_line_past_the_limit_is_an_error_naming_it() {
        let mut text = b"a,b\nc,d\n".to_vec();
        text.extend(std::iter::repeat_n(b'x', MAX_LINE_BYTES as usize + 10));
        let e = lines(&text).unwrap_err();
        assert!(matches!(e, InputError::LineTooLong { line: 3, .. }), "{e}");
        // A NUL-filled stream, like /dev/zero, stops within the limit too.
        let zeros = io::repeat(0).take(64 * MAX_LINE_BYTES);
        let mut c = CsvInput::new(zeros, "z".into(), b',');
        assert!(matches!(c.next_record(), Err(InputError::LineTooLong { line: 1, .. })));
    }

    #[test]
    fn an_unclosed_quote_is_an_error_at_the_end_and_past_the_limit() {
        let e = lines(b"a,b\n1,\"2\n3,4\n").unwrap_err();
        assert!(matches!(e, InputError::UnclosedQuote { line: 2, column: 2, .. }), "{e}");
        let e = lines(b"a,b\n1,\"2").unwrap_err();
        assert!(matches!(e, InputError::UnclosedQuote { line: 2, .. }), "{e}");
        // Quoted fields that close, and doubled quotes inside them, are fine.
        assert_eq!(lines(b"\"a\"\"b\",c\n").unwrap()[0].1, vec!["a\"b", "c"]);
        let mut text = b"a\n\"".to_vec();
        text.extend(std::iter::repeat_n(b'\n', MAX_LINE_BYTES as usize + 10));
        assert!(matches!(
            lines(&text).unwrap_err(),
            InputError::QuotedFieldTooLong { line: 2, .. }
        ));
    }

    #[test]
    fn headers_are_named_on_their_line_and_hint_at_the_delimiter() {
        let mut c = CsvInput::new(&b"\n\nx;y;z\n1;2;3\n"[..], "t.csv".into(), b',');
        let h = c.header(String::new).unwrap();
        assert_eq!(h.line, 3);
        let e = h.require("t.csv", &["x", "y"], b',').unwrap_err().to_string();
        assert!(e.starts_with("t.csv:3: missing required columns: x, y"), "{e}");
        assert!(e.contains("';'-separated"), "{e}");
        let mut c = CsvInput::new(&b"a,b,a\n"[..], "t.csv".into(), b',');
        let h = c.header(String::new).unwrap();
        assert!(h.unique("t.csv").unwrap_err().to_string().contains("appears twice"));
    }

    #[test]
    fn gzip_is_recognised_by_its_bytes() {
        use std::io::Write;
        let dir = std::env::temp_dir().join(format!("ulmd-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("plain-name.csv");
        let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        gz.write_all(b"a,b\n1,2\n").unwrap();
        std::fs::write(&path, gz.finish().unwrap()).unwrap();
        let mut c = CsvInput::open(&Source::from_arg(&path), b',').unwrap();
        assert_eq!(c.header(String::new).unwrap().names, vec!["a", "b"]);
        assert!(c.next_record().unwrap());
        assert_eq!(c.field(1), b"2");
        std::fs::write(&path, [0x1f, 0x8b, 8, 0, 1, 2, 3]).unwrap();
        let mut c = CsvInput::open(&Source::from_arg(&path), b',').unwrap();
        let e = c.next_record().unwrap_err();
        let chain = format!(
            "{e}: {}",
            std::error::Error::source(&e).map_or(String::new(), |s| s.to_string())
        );
        assert!(chain.contains("gzip"), "{chain}");
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(Source::from_arg("-"), Source::Stdin);
    }
}
