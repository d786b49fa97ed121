//! Writing tables in the formats people pipe: CSV, TSV, and JSON lines (one object per
//! row, with the CSV header's names as keys, numbers as numbers, empty fields as null).
//! A table's columns are given once, as a list of names; the header, the CSV/TSV row and
//! the JSON object all come from it.

use crate::trajectory::{push_fixed, push_uint};

/// An output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Format {
    #[default]
    Csv,
    Tsv,
    /// JSON lines: one object per row, no header.
    Jsonl,
}

/// One field of a row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cell<'a> {
    /// No value (an empty CSV field, JSON null).
    Empty,
    /// A number with a fixed number of decimals.
    Fixed(f64, usize),
    /// A whole number.
    Int(u64),
    Bool(bool),
    /// Text (labels, status, flags): never holds a delimiter, a quote or a newline.
    Text(&'a str),
}

impl Cell<'_> {
    /// `Fixed`, or `Empty` for `None`.
    pub fn opt(v: Option<f64>, decimals: usize) -> Cell<'static> {
        v.map_or(Cell::Empty, |v| Cell::Fixed(v, decimals))
    }
}

/// Writes rows of named columns in a format.
#[derive(Debug, Clone)]
pub struct Writer {
    format: Format,
    /// The JSON keys, quoted, with their colon: `"name":`.
    keys: Vec<String>,
    names: Vec<String>,
}

impl Writer {
    pub fn new(format: Format, names: Vec<String>) -> Writer {
        let keys = names.iter().map(|n| format!("\"{n}\":")).collect();
        Writer { format, keys, names }
    }

    pub fn names(&self) -> &[String] {
        &self.names
    }

    fn separator(&self) -> u8 {
        if self.format == Format::Tsv { b'\t' } else { b',' }
    }

    /// Starts a row.
    #[inline]
    pub fn start(&self, out: &mut Vec<u8>) {
        if self.format == Format::Jsonl {
            out.push(b'{');
        }
    }

    /// Before field `k`: the separator, and for JSON the key.
    #[inline]
    pub fn field(&self, out: &mut Vec<u8>, k: usize) {
        let json = self.format == Format::Jsonl;
        if k > 0 {
            out.push(if json { b',' } else { self.separator() });
        }
        if json {
            out.extend_from_slice(self.keys[k].as_bytes());
        }
    }

    /// No value: nothing, or JSON's null.
    #[inline]
    pub fn empty(&self, out: &mut Vec<u8>) {
        if self.format == Format::Jsonl {
            out.extend_from_slice(b"null");
        }
    }

    /// Around a text value: JSON's quotes.
    #[inline]
    pub fn quote(&self, out: &mut Vec<u8>) {
        if self.format == Format::Jsonl {
            out.push(b'"');
        }
    }

    /// Ends a row.
    #[inline]
    pub fn end(&self, out: &mut Vec<u8>) {
        if self.format == Format::Jsonl {
            out.push(b'}');
        }
        out.push(b'\n');
    }

    /// The header line (with its newline); nothing for JSON lines.
    pub fn header(&self, out: &mut Vec<u8>) {
        if self.format == Format::Jsonl {
            return;
        }
        for (k, n) in self.names.iter().enumerate() {
            if k > 0 {
                out.push(self.separator());
            }
            out.extend_from_slice(n.as_bytes());
        }
        out.push(b'\n');
    }

    /// One row (with its newline); `cells` in the order of the names.
    pub fn row(&self, out: &mut Vec<u8>, cells: &[Cell]) {
        debug_assert_eq!(cells.len(), self.names.len());
        self.start(out);
        for (k, c) in cells.iter().enumerate() {
            self.field(out, k);
            match *c {
                Cell::Empty => self.empty(out),
                Cell::Fixed(v, d) if v.is_finite() => push_fixed(out, v, d),
                // Never a NaN in a table: a value that is not a number is no value.
                Cell::Fixed(..) => self.empty(out),
                Cell::Int(n) => push_uint(out, n),
                Cell::Bool(b) => out.extend_from_slice(if b { b"true" } else { b"false" }),
                Cell::Text(t) => {
                    self.quote(out);
                    out.extend_from_slice(t.as_bytes());
                    self.quote(out);
                }
            }
        }
        self.end(out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(format: Format) -> String {
        let w = Writer::new(
            format,
            vec!["x_m".into(), "n".into(), "ok".into(), "status".into(), "e".into()],
        );
        let mut out = Vec::new();
        w.header(&mut out);
        w.row(
            &mut out,
            &[
                Cell::Fixed(-0.5, 3),
                Cell::Int(24),
                Cell::Bool(true),
                Cell::Text("ok"),
                Cell::Empty,
            ],
        );
        w.row(
            &mut out,
            &[
                Cell::Fixed(f64::NAN, 3),
                Cell::Int(0),
                Cell::Bool(false),
                Cell::Text("no_fix"),
                Cell::opt(Some(2.0), 1),
            ],
        );
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn one_column_list_gives_csv_tsv_and_json_lines() {
        assert_eq!(
            write(Format::Csv),
            "x_m,n,ok,status,e\n-0.500,24,true,ok,\n,0,false,no_fix,2.0\n"
        );
        assert_eq!(
            write(Format::Tsv),
            "x_m\tn\tok\tstatus\te\n-0.500\t24\ttrue\tok\t\n\t0\tfalse\tno_fix\t2.0\n"
        );
        assert_eq!(
            write(Format::Jsonl),
            "{\"x_m\":-0.500,\"n\":24,\"ok\":true,\"status\":\"ok\",\"e\":null}\n\
             {\"x_m\":null,\"n\":0,\"ok\":false,\"status\":\"no_fix\",\"e\":2.0}\n"
        );
    }
}
