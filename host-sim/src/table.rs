//! Named f64 columns and their CSV form ([`SignalTable`]): the export of `insideout simulate` and the input of
//! `insideout evaluate --data FILE`.
//!
//! Format: one header line of column names (units in the names, `time_s` first for recordings), then one line per
//! sample, fields separated by `,`. Values are written with Rust's shortest round-trip formatting of `f64`
//! (`Display`, or `LowerExp` below 1e-5 and from 1e16), so reading a file back gives bit-identical values. NaN
//! and infinities are rejected both ways.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::Path;

use crate::error::TableError;

/// A table of equally long, uniquely named f64 columns.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SignalTable {
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
}

impl SignalTable {
    /// A table from `(name, values)` pairs, checking that names are unique and non-empty (and contain no `,` or
    /// line break) and that every column has the same length.
    pub fn from_columns(columns: Vec<(String, Vec<f64>)>) -> Result<SignalTable, TableError> {
        let mut table = SignalTable::default();
        for (name, values) in columns {
            table.push_column(name, values)?;
        }
        Ok(table)
    }

    /// Built by code that guarantees unique names and equal lengths.
    pub(crate) fn from_columns_unchecked(columns: Vec<(String, Vec<f64>)>) -> SignalTable {
        let (names, columns) = columns.into_iter().unzip();
        SignalTable { names, columns }
    }

    /// Appends a column (same checks as [`SignalTable::from_columns`]).
    pub fn push_column(&mut self, name: impl Into<String>, values: Vec<f64>) -> Result<(), TableError> {
        let name = name.into();
        check_name(&name, &self.names, Path::new(""))?;
        if !self.columns.is_empty() && values.len() != self.len() {
            return Err(TableError::LengthMismatch {
                column: name,
                expected: self.len(),
                found: values.len(),
            });
        }
        self.names.push(name);
        self.columns.push(values);
        Ok(())
    }

    /// Column names, in order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The column called `name`, if any.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.columns[i].as_slice())
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// Whether the table has no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Writes the table as CSV to `path`, atomically: into a temporary file in the same directory, then renamed
    /// over `path`. Non-finite values are rejected (naming line and column) and nothing is left behind.
    pub fn write_csv(&self, path: impl AsRef<Path>) -> Result<(), TableError> {
        let path = path.as_ref();
        self.check_finite(path)?;
        let file_name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let tmp = path.with_file_name(format!(".{file_name}.tmp-{}", std::process::id()));
        let io = |source| TableError::Io {
            path: path.to_path_buf(),
            source,
        };
        let result = (|| -> Result<(), std::io::Error> {
            let mut w = BufWriter::with_capacity(1 << 20, fs::File::create(&tmp)?);
            self.write_rows(&mut w)?;
            w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
            fs::rename(&tmp, path)
        })();
        if let Err(e) = result {
            let _ = fs::remove_file(&tmp);
            return Err(io(e));
        }
        Ok(())
    }

    /// The bytes [`SignalTable::write_csv`] would write (so that a table handed over in memory, as from Python, has
    /// the same CRC as the file). A non-finite value is [`TableError::NonFinite`] naming `path` (only a name here).
    pub fn to_csv_bytes(&self, path: impl AsRef<Path>) -> Result<Vec<u8>, TableError> {
        self.check_finite(path.as_ref())?;
        let mut bytes = Vec::new();
        self.write_rows(&mut bytes).map_err(|source| TableError::Io {
            path: path.as_ref().to_path_buf(),
            source,
        })?;
        Ok(bytes)
    }

    fn check_finite(&self, path: &Path) -> Result<(), TableError> {
        for (name, values) in self.names.iter().zip(&self.columns) {
            if let Some(row) = values.iter().position(|v| !v.is_finite()) {
                return Err(TableError::NonFinite {
                    path: path.to_path_buf(),
                    line: row + 2,
                    column: name.clone(),
                });
            }
        }
        Ok(())
    }

    fn write_rows(&self, w: &mut impl Write) -> std::io::Result<()> {
        w.write_all(self.names.join(",").as_bytes())?;
        w.write_all(b"\n")?;
        for row in 0..self.len() {
            for (i, column) in self.columns.iter().enumerate() {
                if i > 0 {
                    w.write_all(b",")?;
                }
                write_value(w, column[row])?;
            }
            w.write_all(b"\n")?;
        }
        Ok(())
    }

    /// Reads a CSV file written by [`SignalTable::write_csv`] (or any CSV of plain numbers with a header line).
    /// Errors name the file, the 1-based line and the column. A trailing `\r` and empty lines are ignored.
    pub fn read_csv(path: impl AsRef<Path>) -> Result<SignalTable, TableError> {
        let path = path.as_ref();
        let text = fs::read_to_string(path).map_err(|source| TableError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        parse_csv(&text, path, &|_| true)
    }

    /// [`SignalTable::read_csv`] of text already read from `path` (which only names the file in errors).
    pub fn from_csv_text(text: &str, path: impl AsRef<Path>) -> Result<SignalTable, TableError> {
        parse_csv(text, path.as_ref(), &|_| true)
    }

    /// [`SignalTable::from_csv_text`] that checks only the columns `checked` selects: in any other column a cell
    /// that is not a finite number (`NaN`, empty, text) is read as NaN, so a column nobody reads cannot make a
    /// file unreadable. The header and the row lengths are checked as before.
    pub fn from_csv_text_checking(
        text: &str,
        path: impl AsRef<Path>,
        checked: impl Fn(&str) -> bool,
    ) -> Result<SignalTable, TableError> {
        parse_csv(text, path.as_ref(), &checked)
    }
}

/// Shortest round-trip text of `v`: plain decimals in [1e-5, 1e16), exponent notation outside (so that tiny
/// derivatives do not become 30-digit strings). Both forms parse back to the same bits.
fn write_value(w: &mut impl Write, v: f64) -> std::io::Result<()> {
    let magnitude = v.abs();
    if v != 0.0 && !(1e-5..1e16).contains(&magnitude) {
        write!(w, "{v:e}")
    } else {
        write!(w, "{v}")
    }
}

fn check_name(name: &str, existing: &[String], path: &Path) -> Result<(), TableError> {
    let bad = |reason| TableError::BadHeader {
        path: path.to_path_buf(),
        column: name.to_string(),
        reason,
    };
    if name.is_empty() {
        return Err(bad("empty column name"));
    }
    if name.contains([',', '\n', '\r']) {
        return Err(bad("column name contains a comma or a line break"));
    }
    if existing.iter().any(|n| n == name) {
        return Err(bad("duplicate column name"));
    }
    Ok(())
}

fn parse_csv(text: &str, path: &Path, checked: &dyn Fn(&str) -> bool) -> Result<SignalTable, TableError> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        return Err(TableError::Empty {
            path: path.to_path_buf(),
        });
    };
    let mut names: Vec<String> = Vec::new();
    for name in header.trim_end_matches('\r').split(',') {
        let name = name.trim();
        check_name(name, &names, path)?;
        names.push(name.to_string());
    }
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    let strict: Vec<bool> = names.iter().map(|n| checked(n)).collect();
    for (index, line) in lines {
        let line_no = index + 1;
        let mut found = 0;
        for (i, field) in line.trim_end_matches('\r').split(',').enumerate() {
            found = i + 1;
            if i >= names.len() {
                continue;
            }
            let field = field.trim();
            if !strict[i] {
                columns[i].push(
                    field
                        .parse()
                        .ok()
                        .filter(|v: &f64| v.is_finite())
                        .unwrap_or(f64::NAN),
                );
                continue;
            }
            let value: f64 = field.parse().map_err(|_| TableError::Parse {
                path: path.to_path_buf(),
                line: line_no,
                column: names[i].clone(),
                text: field.to_string(),
            })?;
            if !value.is_finite() {
                return Err(TableError::NonFinite {
                    path: path.to_path_buf(),
                    line: line_no,
                    column: names[i].clone(),
                });
            }
            columns[i].push(value);
        }
        if found != names.len() {
            return Err(TableError::RaggedRow {
                path: path.to_path_buf(),
                line: line_no,
                expected: names.len(),
                found,
            });
        }
    }
    Ok(SignalTable { names, columns })
}
