//! Text inputs of acinonyx, read the same way by every reader of every crate:
//!
//! * [`read_text`] / [`decode`]: UTF-8, with or without a byte-order mark (the mark is dropped); invalid UTF-8
//!   is an error naming the physical line.
//! * [`LineIndex`]: the **physical** line (1-based) of a byte offset, whatever the line endings: `\n`, `\r\n`
//!   and a lone `\r` each end one line, so CRLF, LF, old-Mac and mixed files number their lines as an editor
//!   does. The `csv` crate's own line counter treats CRLF as two terminators and skips blank lines; its byte
//!   offsets are right, so every CSV reader goes through [`CsvRecords`], which locates each record by its first
//!   byte.
//! * [`csv_message`]: a `csv` error as a sentence, never a debug structure.
//! * [`json_line`]: the physical line and column of a `serde_json` error (which counts `\n` only).
//!
//! Written by hand because no crate does this small job: the `csv` crate's positions are its own, and
//! line-index crates count `\n` only.

use std::path::{Path, PathBuf};

/// A text input that could not be read.
#[derive(Debug, thiserror::Error)]
pub enum TextError {
    /// The file could not be read at all.
    #[error("{}: {source}", path.display())]
    Io {
        /// File.
        path: PathBuf,
        /// Underlying OS error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not UTF-8 text.
    #[error("{}: line {line}: invalid UTF-8 (expected a UTF-8 text file)", path.display())]
    Utf8 {
        /// File.
        path: PathBuf,
        /// Physical line of the first invalid byte.
        line: u64,
    },
    /// The path is not a regular file (a folder, for example).
    #[error("{}: not a file (expected a text file)", path.display())]
    NotAFile {
        /// Path.
        path: PathBuf,
    },
}

/// The UTF-8 byte-order mark.
pub const BOM: &str = "\u{feff}";

/// Reads a text file: UTF-8 with or without a byte-order mark (dropped). A folder is [`TextError::NotAFile`].
pub fn read_text(path: &Path) -> Result<String, TextError> {
    if path.is_dir() {
        return Err(TextError::NotAFile {
            path: path.to_path_buf(),
        });
    }
    let bytes = std::fs::read(path).map_err(|source| TextError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    decode(path, bytes)
}

/// Decodes bytes as UTF-8 text, dropping a leading byte-order mark; `path` names the file in the error.
pub fn decode(path: &Path, bytes: Vec<u8>) -> Result<String, TextError> {
    match String::from_utf8(bytes) {
        Ok(mut s) => {
            if s.starts_with(BOM) {
                s.drain(..BOM.len());
            }
            Ok(s)
        }
        Err(e) => {
            let at = e.utf8_error().valid_up_to();
            let line = LineIndex::new(e.as_bytes()).line(at);
            Err(TextError::Utf8 {
                path: path.to_path_buf(),
                line,
            })
        }
    }
}

/// Physical line numbers of a text: `\n`, `\r\n` and a lone `\r` each end one line.
#[derive(Debug, Clone)]
pub struct LineIndex {
    /// Byte offset of the first byte of each line after the first.
    starts: Vec<usize>,
    len: usize,
}

impl LineIndex {
    /// Indexes the line starts of `bytes` (one pass, one offset per line).
    pub fn new(bytes: &[u8]) -> Self {
        let mut starts = Vec::new();
        let mut i = 0;
        while i < bytes.len() {
            match bytes[i] {
                b'\n' => starts.push(i + 1),
                b'\r' => {
                    if bytes.get(i + 1) == Some(&b'\n') {
                        i += 1;
                    }
                    starts.push(i + 1);
                }
                _ => {}
            }
            i += 1;
        }
        LineIndex {
            starts,
            len: bytes.len(),
        }
    }

    /// 1-based physical line of the byte at `offset` (a line terminator belongs to the line it ends).
    pub fn line(&self, offset: usize) -> u64 {
        let offset = offset.min(self.len);
        self.starts.partition_point(|&s| s <= offset) as u64 + 1
    }

    /// 1-based physical line and column (in characters) of the byte at `offset` of `text`.
    pub fn line_column(&self, text: &str, offset: usize) -> (u64, u64) {
        let line = self.line(offset);
        let start = if line <= 1 {
            0
        } else {
            self.starts[line as usize - 2]
        };
        let offset = offset.min(text.len());
        let col = text
            .get(start..offset)
            .map_or(offset - start, |s| s.chars().count());
        (line, col as u64 + 1)
    }

    /// Number of lines (a final line terminator does not start a new line).
    pub fn n_lines(&self) -> u64 {
        match self.starts.last() {
            Some(&s) if s >= self.len => self.starts.len() as u64,
            _ => self.starts.len() as u64 + 1,
        }
    }
}

/// The physical line and column of a `serde_json` error in `text` (serde_json counts only `\n` as a line end,
/// so a file with lone `\r` line ends would otherwise be "line 1").
pub fn json_line(text: &str, index: &LineIndex, line: usize, column: usize) -> (u64, u64) {
    // Byte offset of serde_json's (line, column): line counted by '\n', column in bytes (1-based).
    let mut offset = 0;
    if line > 1 {
        match text.match_indices('\n').nth(line - 2) {
            Some((i, _)) => offset = i + 1,
            None => return (line as u64, column as u64),
        }
    }
    let offset = (offset + column.saturating_sub(1)).min(text.len());
    index.line_column(text, offset)
}

/// A `csv` error as a sentence (no debug structures).
pub fn csv_message(e: &csv::Error) -> String {
    match e.kind() {
        csv::ErrorKind::Io(err) => err.to_string(),
        csv::ErrorKind::Utf8 { err, .. } => {
            format!(
                "invalid UTF-8 in field {} (expected UTF-8 text)",
                err.field() + 1
            )
        }
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => format!("row has {len} fields, expected {expected_len}"),
        csv::ErrorKind::Seek => "cannot seek in the file".into(),
        csv::ErrorKind::Serialize(m) => m.clone(),
        csv::ErrorKind::Deserialize { err, .. } => match err.field() {
            Some(f) => format!("field {}: {}", f + 1, err.kind()),
            None => err.kind().to_string(),
        },
        _ => "malformed CSV".into(),
    }
}

/// One CSV record with the physical line it starts on.
#[derive(Debug, Clone)]
pub struct Record {
    /// 1-based physical line of the record's first byte.
    pub line: u64,
    /// The fields, trimmed of surrounding white space.
    pub fields: Vec<String>,
}

/// A CSV problem at a physical line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("line {line}: {message}")]
pub struct CsvProblem {
    /// 1-based physical line.
    pub line: u64,
    /// What is wrong.
    pub message: String,
}

/// The records of a CSV text (no header interpretation; rows may differ in length), each located by its
/// physical line. A leading byte-order mark is dropped; blank lines are skipped.
pub struct CsvRecords<'a> {
    bytes: &'a [u8],
    index: LineIndex,
    reader: csv::Reader<&'a [u8]>,
    record: csv::ByteRecord,
}

impl<'a> CsvRecords<'a> {
    /// Reads records from `bytes` (the whole file).
    pub fn new(bytes: &'a [u8]) -> Self {
        let reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .from_reader(bytes);
        CsvRecords {
            bytes,
            index: LineIndex::new(bytes),
            reader,
            record: csv::ByteRecord::new(),
        }
    }

    /// Physical line of a byte offset where the `csv` crate says a record starts (it may point at the line
    /// terminator before the record, or at skipped blank lines).
    fn line_at(&self, offset: usize) -> u64 {
        let mut i = offset.min(self.bytes.len());
        while i < self.bytes.len() && matches!(self.bytes[i], b'\r' | b'\n') {
            i += 1;
        }
        self.index.line(i)
    }

    /// The line index of the whole text.
    pub fn index(&self) -> &LineIndex {
        &self.index
    }
}

impl Iterator for CsvRecords<'_> {
    type Item = Result<Record, CsvProblem>;

    fn next(&mut self) -> Option<Self::Item> {
        match self.reader.read_byte_record(&mut self.record) {
            Ok(false) => None,
            Ok(true) => {
                let start = self.record.position().map_or(0, |p| p.byte() as usize);
                let line = self.line_at(start);
                let mut fields = Vec::with_capacity(self.record.len());
                for (i, f) in self.record.iter().enumerate() {
                    match std::str::from_utf8(f) {
                        Ok(s) => {
                            let s = if i == 0 && line == 1 {
                                s.trim_start_matches('\u{feff}')
                            } else {
                                s
                            };
                            fields.push(s.trim().to_string());
                        }
                        Err(_) => {
                            return Some(Err(CsvProblem {
                                line,
                                message: format!(
                                    "invalid UTF-8 in field {} (expected UTF-8 text)",
                                    i + 1
                                ),
                            }))
                        }
                    }
                }
                Some(Ok(Record { line, fields }))
            }
            Err(e) => {
                let line = e
                    .position()
                    .map_or(self.index.n_lines(), |p| self.line_at(p.byte() as usize));
                Some(Err(CsvProblem {
                    line,
                    message: csv_message(&e),
                }))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(text: &str) -> Vec<(u64, String)> {
        CsvRecords::new(text.as_bytes())
            .map(|r| {
                let r = r.unwrap();
                (r.line, r.fields[0].clone())
            })
            .collect()
    }

    #[test]
    fn physical_lines_whatever_the_line_endings() {
        let want = |v: &[(u64, &str)]| {
            v.iter()
                .map(|(l, s)| (*l, s.to_string()))
                .collect::<Vec<_>>()
        };
        assert_eq!(
            lines("a,b\r\n1,2\r\n3,4\r\n"),
            want(&[(1, "a"), (2, "1"), (3, "3")])
        );
        assert_eq!(
            lines("a,b\n1,2\r\n3,4\n5,6\r\n"),
            want(&[(1, "a"), (2, "1"), (3, "3"), (4, "5")])
        );
        assert_eq!(
            lines("a,b\r1,2\r3,4\r"),
            want(&[(1, "a"), (2, "1"), (3, "3")])
        );
        assert_eq!(lines("a,b\n\n\r\n1,2\n"), want(&[(1, "a"), (4, "1")]));
        assert_eq!(lines("\u{feff}a,b\r\n1,2"), want(&[(1, "a"), (2, "1")]));
        // A quoted field spanning lines: the next record is on its own physical line.
        assert_eq!(
            lines("\"x\r\ny\",1\r\n2,3\r\n"),
            want(&[(1, "x\r\ny"), (3, "2")])
        );
    }

    #[test]
    fn line_index() {
        let ix = LineIndex::new(b"ab\r\ncd\ref\ngh");
        assert_eq!(
            [0, 2, 3, 4, 6, 7, 9, 10, 11].map(|o| ix.line(o)),
            [1, 1, 1, 2, 2, 3, 3, 4, 4]
        );
        assert_eq!(ix.n_lines(), 4);
        assert_eq!(LineIndex::new(b"a\n").n_lines(), 1);
        assert_eq!(ix.line_column("ab\r\ncd\ref\ngh", 8), (3, 2));
    }

    #[test]
    fn decode_drops_the_bom_and_locates_bad_bytes() {
        let p = Path::new("f.json");
        assert_eq!(decode(p, b"\xef\xbb\xbf{}".to_vec()).unwrap(), "{}");
        match decode(p, b"a\r\nb\r\n\xff".to_vec()).unwrap_err() {
            TextError::Utf8 { line, .. } => assert_eq!(line, 3),
            e => panic!("{e}"),
        }
    }

    #[test]
    fn json_errors_on_physical_lines() {
        let text = "{\r\"a\": 1,\r\"b\": x}";
        let e = serde_json_like_error_position(text);
        let ix = LineIndex::new(text.as_bytes());
        assert_eq!(json_line(text, &ix, e.0, e.1).0, 3);
    }

    /// serde_json's (line, column) convention: lines by '\n' only, column = bytes since the line start.
    fn serde_json_like_error_position(text: &str) -> (usize, usize) {
        let at = text.find('x').unwrap();
        let line = text[..at].matches('\n').count() + 1;
        let start = text[..at].rfind('\n').map_or(0, |i| i + 1);
        (line, at - start + 1)
    }

    #[test]
    fn csv_messages_are_sentences() {
        let mut r = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(&b"a,b\n1\n"[..]);
        let e = r.records().nth(1).unwrap().unwrap_err();
        let m = csv_message(&e);
        assert_eq!(m, "row has 1 fields, expected 2");
    }
}
