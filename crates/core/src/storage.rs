//! OpenSim storage files (`.mot` / `.sto`): the [`Storage`] table of time
//! series, its reader ([`Storage::read`], [`Storage::parse`]) and writer
//! ([`Storage::to_sto_string`], [`Storage::write`]), and the
//! [`StorageError`] / [`StorageWarning`] types that point at `file:line`.
//!
//! # Format
//!
//! ```text
//! Coordinates                      <- title (optional; first line without '=')
//! version=1
//! nRows=211                        <- data rows
//! nColumns=24                      <- columns, counting time
//! inDegrees=yes
//! DataType=double                  <- any other key=value: kept as metadata
//! Units are S.I. units             <- free text: kept as metadata with key ""
//! endheader
//! time  pelvis_tilt  pelvis_list   <- labels (tabs, or runs of spaces)
//! 0.5   4.76         0.40          <- one row per line
//! ```
//!
//! Old SIMM headers (`datacolumns N`, `datarows M`, `range a b`) are accepted
//! too. Blank lines in the header, between `endheader` and the labels, and
//! between or after rows are ignored; `\r\n` line ends are fine.

use std::collections::HashMap;
use std::fmt::{self, Write as _};
use std::path::Path;

use crate::atomic_write::write_atomic;

/// How many "time is not increasing" warnings are reported one by one before
/// the rest are summarised in a single warning.
const MAX_TIME_WARNINGS: usize = 10;

/// How many labels an error message lists when it shows the label line.
const LABELS_IN_MESSAGES: usize = 5;

/// Header keys that are regenerated on write and so never kept as metadata
/// (compared case-insensitively).
const RESERVED_KEYS: [&str; 6] = ["version", "nrows", "ncolumns", "indegrees", "datarows", "datacolumns"];

/// A storage file that could not be read, parsed or written.
///
/// Displays as `FILE:LINE: message`, or `FILE: message` when no single line is
/// to blame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StorageError {
    /// The file (or other source name) concerned; may be empty.
    pub source: String,
    /// The 1-based line at fault, if any.
    pub line: Option<usize>,
    /// What went wrong.
    pub message: String,
}

/// Something suspicious but readable in a storage file, such as time that
/// does not increase or a header row count that disagrees with the data.
///
/// Displays like [`StorageError`]: `FILE:LINE: message` or `FILE: message`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StorageWarning {
    /// The file (or other source name) concerned; may be empty.
    pub source: String,
    /// The 1-based line concerned, if any.
    pub line: Option<usize>,
    /// What looks wrong.
    pub message: String,
}

/// Writes `source:line: message`, leaving out the parts that are absent.
fn fmt_located(f: &mut fmt::Formatter<'_>, source: &str, line: Option<usize>, message: &str) -> fmt::Result {
    match (source.is_empty(), line) {
        (false, Some(line)) => write!(f, "{source}:{line}: {message}"),
        (false, None) => write!(f, "{source}: {message}"),
        (true, Some(line)) => write!(f, "line {line}: {message}"),
        (true, None) => f.write_str(message),
    }
}

impl fmt::Display for StorageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt_located(f, &self.source, self.line, &self.message)
    }
}

impl std::error::Error for StorageError {}

impl fmt::Display for StorageWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt_located(f, &self.source, self.line, &self.message)
    }
}

impl StorageError {
    fn new(source: &str, line: Option<usize>, message: impl Into<String>) -> Self {
        Self {
            source: source.to_owned(),
            line,
            message: message.into(),
        }
    }
}

impl StorageWarning {
    fn new(source: &str, line: Option<usize>, message: impl Into<String>) -> Self {
        Self {
            source: source.to_owned(),
            line,
            message: message.into(),
        }
    }
}

/// A table of time series: one `time` column and any number of labelled data
/// columns of `f64`, as stored in OpenSim `.mot` / `.sto` files.
///
/// The data is held column by column, so [`Storage::column`] is a slice.
///
/// `labels` and `time` are public for convenient reading and renaming; add rows
/// with [`Storage::push_row`] rather than by growing `time` directly, which
/// would leave the data columns short (missing values read back as NaN).
#[derive(Debug, Clone)]
pub struct Storage {
    /// The title line of the header (`""` if there is none).
    pub name: String,
    /// The header's `inDegrees` flag; `None` if the header has none.
    pub in_degrees: Option<bool>,
    /// Every other header entry, in file order. Free-text header lines (no
    /// `=`) are kept with an empty key. `version`, `nRows`, `nColumns`,
    /// `inDegrees` and the SIMM `datarows` / `datacolumns` are not kept: they
    /// are regenerated on write.
    pub metadata: Vec<(String, String)>,
    /// Data column labels, without the time column.
    pub labels: Vec<String>,
    /// The time of each row.
    pub time: Vec<f64>,
    /// `columns[c][r]`: the value of data column `c` at row `r`.
    columns: Vec<Vec<f64>>,
    /// The 1-based source line of each row (`None` for rows pushed later).
    row_lines: Vec<Option<usize>>,
    /// Where the table was parsed from (`""` for a new table).
    source: String,
    /// Warnings recorded while parsing.
    warnings: Vec<StorageWarning>,
}

impl Storage {
    /// An empty table (no rows) with the given title and data column labels.
    pub fn new(name: impl Into<String>, labels: Vec<String>) -> Self {
        let columns = vec![Vec::new(); labels.len()];
        Self {
            name: name.into(),
            in_degrees: None,
            metadata: Vec::new(),
            labels,
            time: Vec::new(),
            columns,
            row_lines: Vec::new(),
            source: String::new(),
            warnings: Vec::new(),
        }
    }

    /// Reads a storage file. Warnings found while parsing are kept in the
    /// table (see [`Storage::warnings`]).
    ///
    /// # Errors
    ///
    /// See [`Storage::read_with_warnings`].
    pub fn read(path: &Path) -> Result<Storage, StorageError> {
        Self::read_with_warnings(path).map(|(storage, _)| storage)
    }

    /// Reads a storage file, returning the table and the warnings found.
    ///
    /// # Errors
    ///
    /// When the file cannot be read (the OS error is included), is not UTF-8
    /// text, or is malformed (see [`Storage::parse`]).
    pub fn read_with_warnings(path: &Path) -> Result<(Storage, Vec<StorageWarning>), StorageError> {
        let source = path.display().to_string();
        let bytes =
            std::fs::read(path).map_err(|e| StorageError::new(&source, None, format!("cannot read file: {e}")))?;
        let text = std::str::from_utf8(&bytes).map_err(|e| {
            let bad = e.valid_up_to();
            let before = &bytes[..bad];
            let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
            let column = bad - before.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1) + 1;
            let byte = bytes.get(bad).copied().unwrap_or(0);
            StorageError::new(
                &source,
                Some(line),
                format!(
                    "not UTF-8 text (byte 0x{byte:02x} at column {column}); \
                     a storage file must be plain text"
                ),
            )
        })?;
        Self::parse(text, &source)
    }

    /// Parses the text of a storage file; `source` names it in errors,
    /// warnings and [`Storage::source`].
    ///
    /// # Errors
    ///
    /// When the text has no `endheader` line, no label line, a first column
    /// other than `time`, a duplicate label, a row with the wrong number of
    /// values, a value that is not a number, or a time that is not finite.
    /// Time that does not increase, and `nRows` / `nColumns` that disagree with
    /// the data, are only warnings.
    pub fn parse(text: &str, source: &str) -> Result<(Storage, Vec<StorageWarning>), StorageError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut lines = text.lines().enumerate().map(|(i, line)| (i + 1, line));
        let mut warnings = Vec::new();

        let header = parse_header(&mut lines, source, &mut warnings)?;

        // The label line: the first non-blank line after `endheader`.
        let (label_line, label_text) = lines
            .by_ref()
            .map(|(n, line)| (n, line.trim()))
            .find(|(_, line)| !line.is_empty())
            .ok_or_else(|| {
                StorageError::new(
                    source,
                    Some(header.end_line),
                    "no column labels after 'endheader' (expected a line like 'time\tlabel1\t...')",
                )
            })?;
        let all_labels = split_labels(label_text);
        check_labels(&all_labels, source, label_line)?;
        let labels: Vec<String> = all_labels[1..].iter().map(|s| (*s).to_owned()).collect();

        let mut storage = Storage::new(header.name, labels);
        storage.in_degrees = header.in_degrees;
        storage.metadata = header.metadata;
        storage.source = source.to_owned();

        let expected = all_labels.len();
        let mut row_values = Vec::with_capacity(expected);
        let mut previous_time: Option<(f64, usize)> = None;
        let mut time_warnings = 0usize;
        while let Some((line_no, line)) = lines.next() {
            let trimmed = line.trim();
            if trimmed.is_empty() {
                continue;
            }
            let count = trimmed.split_whitespace().count();
            if count != expected {
                let last = lines.clone().all(|(_, rest)| rest.trim().is_empty());
                let hint = if last && count < expected {
                    " (is the file truncated?)"
                } else {
                    ""
                };
                return Err(StorageError::new(
                    source,
                    Some(line_no),
                    format!(
                        "expected {expected} values (time + {} columns), got {count}{hint}",
                        expected - 1
                    ),
                ));
            }
            row_values.clear();
            for (col, token) in trimmed.split_whitespace().enumerate() {
                let value = parse_number(token).ok_or_else(|| {
                    StorageError::new(
                        source,
                        Some(line_no),
                        format!(
                            "column '{}' (column {}): '{}' is not a number",
                            all_labels[col],
                            col + 1,
                            shorten(token)
                        ),
                    )
                })?;
                row_values.push(value);
            }
            let time = row_values[0];
            if !time.is_finite() {
                return Err(StorageError::new(
                    source,
                    Some(line_no),
                    format!("time '{}' is not a finite number", shorten(trimmed_first(trimmed))),
                ));
            }
            if let Some((prev, prev_line)) = previous_time
                && time <= prev
            {
                time_warnings += 1;
                if time_warnings <= MAX_TIME_WARNINGS {
                    warnings.push(StorageWarning::new(
                        source,
                        Some(line_no),
                        format!("time {time} does not increase (previous row, line {prev_line}, has time {prev})"),
                    ));
                }
            }
            previous_time = Some((time, line_no));
            storage.time.push(time);
            for (column, &value) in storage.columns.iter_mut().zip(&row_values[1..]) {
                column.push(value);
            }
            storage.row_lines.push(Some(line_no));
        }
        if time_warnings > MAX_TIME_WARNINGS {
            warnings.push(StorageWarning::new(
                source,
                None,
                format!(
                    "time does not increase at {} more rows",
                    time_warnings - MAX_TIME_WARNINGS
                ),
            ));
        }

        if let Some((declared, line)) = header.n_rows
            && declared != storage.n_rows()
        {
            warnings.push(StorageWarning::new(
                source,
                Some(line),
                format!(
                    "header says {declared} rows but the file has {} data rows",
                    storage.n_rows()
                ),
            ));
        }
        if let Some((declared, line)) = header.n_columns
            && declared != expected
        {
            warnings.push(StorageWarning::new(
                source,
                Some(line),
                format!(
                    "header says {declared} columns but the label line (line {label_line}) \
                     has {expected}, counting time"
                ),
            ));
        }

        storage.warnings = warnings.clone();
        Ok((storage, warnings))
    }

    /// The number of rows.
    pub fn n_rows(&self) -> usize {
        self.time.len()
    }

    /// The index (into [`Storage::labels`]) of the data column labelled
    /// `label`, matched exactly. The time column is not a data column.
    pub fn column_index(&self, label: &str) -> Option<usize> {
        self.labels.iter().position(|l| l == label)
    }

    /// The value at `row` of data column `col`.
    ///
    /// # Panics
    ///
    /// If `row` or `col` is out of range; see [`Storage::get`].
    pub fn value(&self, row: usize, col: usize) -> f64 {
        self.columns[col][row]
    }

    /// The value at `row` of data column `col`, or `None` if out of range.
    pub fn get(&self, row: usize, col: usize) -> Option<f64> {
        self.columns.get(col)?.get(row).copied()
    }

    /// All values of data column `col`, one per row.
    ///
    /// # Panics
    ///
    /// If `col` is out of range (`col >= labels.len()`).
    pub fn column(&self, col: usize) -> &[f64] {
        &self.columns[col]
    }

    /// All values of the data column labelled `label`, if there is one.
    pub fn column_by_label(&self, label: &str) -> Option<&[f64]> {
        self.columns.get(self.column_index(label)?).map(Vec::as_slice)
    }

    /// The data values of `row` (without its time), one per label.
    ///
    /// # Panics
    ///
    /// If `row` is out of range (`row >= n_rows()`).
    pub fn row(&self, row: usize) -> Vec<f64> {
        assert!(row < self.n_rows(), "row {row} out of range ({} rows)", self.n_rows());
        (0..self.labels.len())
            .map(|col| self.get(row, col).unwrap_or(f64::NAN))
            .collect()
    }

    /// Appends a row at `time` with one value per label.
    ///
    /// # Errors
    ///
    /// If `values.len()` differs from `labels.len()` or `time` is not finite;
    /// the table is then unchanged.
    pub fn push_row(&mut self, time: f64, values: &[f64]) -> Result<(), StorageError> {
        if values.len() != self.labels.len() {
            return Err(StorageError::new(
                &self.source,
                None,
                format!(
                    "push_row: expected {} values (one per label), got {}",
                    self.labels.len(),
                    values.len()
                ),
            ));
        }
        if !time.is_finite() {
            return Err(StorageError::new(
                &self.source,
                None,
                format!("push_row: time {time} is not finite"),
            ));
        }
        self.normalize();
        self.time.push(time);
        for (column, &value) in self.columns.iter_mut().zip(values) {
            column.push(value);
        }
        self.row_lines.push(None);
        Ok(())
    }

    /// The 1-based line of the file that `row` was read from; `None` for rows
    /// added with [`Storage::push_row`] or out of range.
    pub fn source_line_of_row(&self, row: usize) -> Option<usize> {
        self.row_lines.get(row).copied().flatten()
    }

    /// The path or name the table was parsed from (`""` for a new table).
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The warnings recorded when the table was parsed.
    pub fn warnings(&self) -> &[StorageWarning] {
        &self.warnings
    }

    /// The table as the text of a storage file (version 1, tab-separated).
    ///
    /// Numbers are printed so that they parse back to the same bits (NaN
    /// stays NaN). `inDegrees` is written as `no` when it is `None`. The title
    /// line is left out when `name` is empty; line breaks in the title,
    /// metadata and labels, and tabs in labels, become spaces. Metadata with a
    /// reserved key (`version`, `nRows`, `nColumns`, `inDegrees`, `datarows`,
    /// `datacolumns`) is skipped, since those are written from the data.
    pub fn to_sto_string(&self) -> String {
        let n_values = self.n_rows() * (self.labels.len() + 1);
        let mut out = String::with_capacity(256 + 16 * self.labels.len() + 14 * n_values);
        let name = one_line(&self.name);
        if !name.trim().is_empty() {
            out.push_str(name.trim());
            out.push('\n');
        }
        let degrees = if self.in_degrees == Some(true) { "yes" } else { "no" };
        // Writing to a String cannot fail.
        let _ = write!(
            out,
            "version=1\nnRows={}\nnColumns={}\ninDegrees={degrees}\n",
            self.n_rows(),
            self.labels.len() + 1
        );
        for (key, value) in &self.metadata {
            let (key, value) = (one_line(key), one_line(value));
            if key.is_empty() {
                let text = value.trim();
                if !text.is_empty() && !text.eq_ignore_ascii_case("endheader") {
                    out.push_str(text);
                    out.push('\n');
                }
            } else if !is_reserved(key.trim()) {
                let _ = writeln!(out, "{}={}", key.trim(), value.trim());
            }
        }
        out.push_str("endheader\ntime");
        for label in &self.labels {
            out.push('\t');
            out.push_str(&label.replace(['\t', '\r', '\n'], " "));
        }
        out.push('\n');
        for (row, &time) in self.time.iter().enumerate() {
            push_number(&mut out, time);
            for col in 0..self.labels.len() {
                out.push('\t');
                push_number(&mut out, self.get(row, col).unwrap_or(f64::NAN));
            }
            out.push('\n');
        }
        out
    }

    /// Writes the table to `path` (see [`Storage::to_sto_string`]) atomically:
    /// a failed write leaves any existing file untouched.
    ///
    /// # Errors
    ///
    /// When the file cannot be written; the OS error is included.
    pub fn write(&self, path: &Path) -> Result<(), StorageError> {
        write_atomic(path, self.to_sto_string().as_bytes())
            .map_err(|e| StorageError::new(&path.display().to_string(), None, format!("cannot write file: {e}")))
    }

    /// Restores the shape invariant (one column per label, one value per row)
    /// after direct edits of the public fields, padding with NaN.
    fn normalize(&mut self) {
        let rows = self.n_rows();
        self.columns.resize_with(self.labels.len(), Vec::new);
        for column in &mut self.columns {
            column.resize(rows, f64::NAN);
        }
        self.row_lines.resize(rows, None);
    }
}

/// What the header says, up to and including `endheader`.
struct Header {
    name: String,
    in_degrees: Option<bool>,
    metadata: Vec<(String, String)>,
    /// Declared row count and its line.
    n_rows: Option<(usize, usize)>,
    /// Declared column count (including time) and its line.
    n_columns: Option<(usize, usize)>,
    /// The line of `endheader`.
    end_line: usize,
}

/// Reads header lines up to `endheader`.
fn parse_header<'a>(
    lines: &mut impl Iterator<Item = (usize, &'a str)>,
    source: &str,
    warnings: &mut Vec<StorageWarning>,
) -> Result<Header, StorageError> {
    let mut header = Header {
        name: String::new(),
        in_degrees: None,
        metadata: Vec::new(),
        n_rows: None,
        n_columns: None,
        end_line: 0,
    };
    let mut first = true;
    let mut line_count = 0;
    for (line_no, raw) in lines {
        line_count = line_no;
        let line = raw.trim();
        if line.eq_ignore_ascii_case("endheader") {
            header.end_line = line_no;
            return Ok(header);
        }
        if line.is_empty() {
            continue;
        }
        let is_first = std::mem::take(&mut first);
        if let Some((key, value)) = line.split_once('=') {
            header_entry(&mut header, key.trim(), value.trim(), line_no, source, warnings);
        } else if let Some((key, value)) = simm_entry(line) {
            header_entry(&mut header, key, &value, line_no, source, warnings);
        } else if is_first {
            header.name = line.to_owned();
        } else {
            header.metadata.push((String::new(), line.to_owned()));
        }
    }
    let message = if line_count == 0 {
        "empty file: no header (expected lines ending with 'endheader')".to_owned()
    } else {
        format!("no 'endheader' line in {line_count} lines: this is not a storage file")
    };
    Err(StorageError::new(source, None, message))
}

/// Interprets one `key=value` header entry.
fn header_entry(
    header: &mut Header,
    key: &str,
    value: &str,
    line_no: usize,
    source: &str,
    warnings: &mut Vec<StorageWarning>,
) {
    let lower = key.to_ascii_lowercase();
    match lower.as_str() {
        "nrows" | "datarows" | "ncolumns" | "datacolumns" => match value.parse::<usize>() {
            Ok(n) if lower.ends_with("rows") => header.n_rows = Some((n, line_no)),
            Ok(n) => header.n_columns = Some((n, line_no)),
            Err(_) => warnings.push(StorageWarning::new(
                source,
                Some(line_no),
                format!("{key} '{}' is not a count; ignored", shorten(value)),
            )),
        },
        "indegrees" => {
            header.in_degrees = match value.to_ascii_lowercase().as_str() {
                "yes" | "true" | "1" => Some(true),
                "no" | "false" | "0" => Some(false),
                _ => {
                    warnings.push(StorageWarning::new(
                        source,
                        Some(line_no),
                        format!("inDegrees '{}' is neither yes nor no; ignored", shorten(value)),
                    ));
                    None
                }
            }
        }
        "version" => {}
        _ => header.metadata.push((key.to_owned(), value.to_owned())),
    }
}

/// An old SIMM header line (`datarows 211`, `datacolumns 24`, `range 0 1`) as
/// a key and value.
fn simm_entry(line: &str) -> Option<(&'static str, String)> {
    let mut words = line.split_whitespace();
    let key = words.next()?;
    let rest: Vec<&str> = words.collect();
    let known = ["datarows", "datacolumns", "range"]
        .into_iter()
        .find(|k| k.eq_ignore_ascii_case(key))?;
    // Only lines shaped like SIMM's count wins, so that a title such as
    // "range of motion" stays a title.
    let shaped = match known {
        "range" => rest.len() == 2 && rest.iter().all(|w| parse_number(w).is_some()),
        _ => rest.len() == 1 && rest[0].parse::<usize>().is_ok(),
    };
    shaped.then(|| (known, rest.join(" ")))
}

/// Splits the label line: on tabs if it has any (so labels may contain
/// spaces), else on runs of whitespace. Empty fields are dropped.
fn split_labels(line: &str) -> Vec<&str> {
    if line.contains('\t') {
        line.split('\t').map(str::trim).filter(|s| !s.is_empty()).collect()
    } else {
        line.split_whitespace().collect()
    }
}

/// Checks that the first label is `time` and that no label repeats.
fn check_labels(labels: &[&str], source: &str, line: usize) -> Result<(), StorageError> {
    let first = labels.first().copied().unwrap_or("");
    if !first.eq_ignore_ascii_case("time") {
        let mut shown: Vec<String> = labels
            .iter()
            .take(LABELS_IN_MESSAGES)
            .map(|l| format!("'{}'", shorten(l)))
            .collect();
        if labels.len() > LABELS_IN_MESSAGES {
            shown.push("...".to_owned());
        }
        return Err(StorageError::new(
            source,
            Some(line),
            format!(
                "no time column: the first column must be 'time', but the labels are {}",
                shown.join(", ")
            ),
        ));
    }
    let mut seen: HashMap<&str, usize> = HashMap::with_capacity(labels.len());
    for (i, &label) in labels.iter().enumerate() {
        if let Some(previous) = seen.insert(label, i) {
            return Err(StorageError::new(
                source,
                Some(line),
                format!(
                    "duplicate column label '{}' in columns {} and {}",
                    shorten(label),
                    previous + 1,
                    i + 1
                ),
            ));
        }
    }
    Ok(())
}

/// Parses one value: anything Rust's `f64` parser accepts (`1`, `-1.2e-05`,
/// `nan`, `-nan`, `inf`, `Infinity`), plus the NaN / infinity spellings of
/// Microsoft's C runtime (`-nan(ind)`, `1.#QNAN`, `-1.#IND`, `1.#INF`).
/// Numbers too large for `f64` become infinite.
fn parse_number(token: &str) -> Option<f64> {
    if let Ok(value) = token.parse::<f64>() {
        return Some(value);
    }
    let unsigned = token.trim_start_matches(['+', '-']);
    let negative = token.starts_with('-');
    let lower = unsigned.to_ascii_lowercase();
    if lower.starts_with("nan(") && lower.ends_with(')') {
        return Some(f64::NAN);
    }
    match lower.strip_prefix("1.#")? {
        "qnan" | "snan" | "ind" => Some(f64::NAN),
        "inf" if negative => Some(f64::NEG_INFINITY),
        "inf" => Some(f64::INFINITY),
        _ => None,
    }
}

/// The first whitespace-separated field of a line.
fn trimmed_first(line: &str) -> &str {
    line.split_whitespace().next().unwrap_or("")
}

/// `text`, cut to a length fit for an error message.
fn shorten(text: &str) -> String {
    const MAX: usize = 40;
    match text.char_indices().nth(MAX) {
        Some((cut, _)) => format!("{}...", &text[..cut]),
        None => text.to_owned(),
    }
}

/// `text` with line breaks replaced by spaces.
fn one_line(text: &str) -> String {
    text.replace(['\r', '\n'], " ")
}

/// Whether `key` is regenerated on write rather than kept as metadata.
fn is_reserved(key: &str) -> bool {
    RESERVED_KEYS.iter().any(|k| k.eq_ignore_ascii_case(key))
}

/// Appends `value` in the shortest form that parses back to the same bits:
/// plain decimal for ordinary magnitudes, exponent form for very large or
/// small ones, `NaN`, `inf` and `-inf` otherwise.
fn push_number(out: &mut String, value: f64) {
    let magnitude = value.abs();
    // Writing to a String cannot fail.
    let _ = if value != 0.0 && value.is_finite() && !(1e-5..1e16).contains(&magnitude) {
        write!(out, "{value:e}")
    } else {
        write!(out, "{value}")
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = "\
Coordinates
version=1
nRows=3
nColumns=3
inDegrees=yes
DataType=double
Units are S.I. units
endheader
time\tknee\thip
0.0\t1.5\t-2
0.1\t2.5e-3\tnan
0.2\t-0\tinf
";

    fn parse_ok(text: &str) -> (Storage, Vec<StorageWarning>) {
        match Storage::parse(text, "test.sto") {
            Ok(parsed) => parsed,
            Err(e) => panic!("unexpected error: {e}"),
        }
    }

    fn parse_err(text: &str) -> StorageError {
        match Storage::parse(text, "test.sto") {
            Ok((s, _)) => panic!("expected an error, parsed {} rows", s.n_rows()),
            Err(e) => e,
        }
    }

    /// Asserts that `message` contains every one of `parts`.
    fn assert_mentions(message: &str, parts: &[&str]) {
        for part in parts {
            assert!(message.contains(part), "{message:?} does not mention {part:?}");
        }
    }

    #[test]
    fn parses_header_labels_and_values() {
        let (s, warnings) = parse_ok(SMALL);
        assert!(warnings.is_empty(), "{warnings:?}");
        assert_eq!(s.name, "Coordinates");
        assert_eq!(s.in_degrees, Some(true));
        assert_eq!(
            s.metadata,
            vec![
                ("DataType".to_owned(), "double".to_owned()),
                (String::new(), "Units are S.I. units".to_owned()),
            ]
        );
        assert_eq!(s.labels, ["knee", "hip"]);
        assert_eq!(s.n_rows(), 3);
        assert_eq!(s.time, [0.0, 0.1, 0.2]);
        assert_eq!(s.column(0), [1.5, 2.5e-3, 0.0]);
        assert!(s.value(2, 0).is_sign_negative(), "-0 keeps its sign");
        assert_eq!(s.value(0, 1), -2.0);
        assert!(s.value(1, 1).is_nan());
        assert_eq!(s.value(2, 1), f64::INFINITY);
        assert_eq!(s.row(0), [1.5, -2.0]);
        assert_eq!(s.column_index("hip"), Some(1));
        assert_eq!(s.column_index("time"), None);
        assert_eq!(s.column_index("HIP"), None);
        assert_eq!(s.column_by_label("knee"), Some(&[1.5, 2.5e-3, 0.0][..]));
        assert_eq!(s.get(3, 0), None);
        assert_eq!(s.get(0, 2), None);
        assert_eq!(s.source(), "test.sto");
        assert_eq!(s.source_line_of_row(0), Some(10));
        assert_eq!(s.source_line_of_row(2), Some(12));
        assert_eq!(s.source_line_of_row(3), None);
    }

    #[test]
    fn accepts_crlf_spaces_blank_lines_and_case() {
        let text = "title\r\n\r\nnRows=2\r\nnColumns=3\r\nENDHEADER\r\n\r\n\r\n\
                    Time   a    b  \r\n  1   2\t3\r\n\r\n2 -1.2e-05 NaN\t\r\n\r\n\r\n   \r\n";
        let (s, warnings) = parse_ok(text);
        assert!(warnings.is_empty(), "{warnings:?}");
        assert_eq!(s.name, "title");
        assert_eq!(s.in_degrees, None);
        assert_eq!(s.labels, ["a", "b"]);
        assert_eq!(s.time, [1.0, 2.0]);
        assert_eq!(s.row(1)[0], -1.2e-05);
        assert!(s.row(1)[1].is_nan());
        assert_eq!(s.source_line_of_row(0), Some(9));
        assert_eq!(s.source_line_of_row(1), Some(11));
    }

    #[test]
    fn accepts_a_byte_order_mark_and_no_title() {
        let (s, _) = parse_ok("\u{feff}version=1\ninDegrees=no\nendheader\ntime\tx\n0\t1\n");
        assert_eq!(s.name, "");
        assert_eq!(s.in_degrees, Some(false));
        assert!(s.metadata.is_empty());
        assert_eq!(s.labels, ["x"]);
    }

    #[test]
    fn tab_separated_labels_may_contain_spaces() {
        let (s, _) = parse_ok("endheader\ntime\tleft knee\tright knee\t\n0\t1\t2\n");
        assert_eq!(s.labels, ["left knee", "right knee"]);
    }

    #[test]
    fn accepts_simm_headers() {
        let text = "walk\ndatacolumns 3\ndatarows 2\nrange 0.5 0.6\nendheader\n\
                    time x y\n0.5 1 2\n0.6 3 4\n";
        let (s, warnings) = parse_ok(text);
        assert!(warnings.is_empty(), "{warnings:?}");
        assert_eq!(s.name, "walk");
        assert_eq!(s.metadata, vec![("range".to_owned(), "0.5 0.6".to_owned())]);
        assert_eq!(s.column(1), [2.0, 4.0]);

        let (_, warnings) = parse_ok("datarows 5\ndatacolumns 4\nendheader\ntime x\n0 1\n");
        assert_eq!(warnings.len(), 2, "{warnings:?}");
        assert_eq!(warnings[0].line, Some(1));
        assert_mentions(&warnings[0].message, &["5 rows", "1 data rows"]);
        assert_eq!(warnings[1].line, Some(2));
        assert_mentions(&warnings[1].message, &["4 columns", "has 2"]);
    }

    #[test]
    fn accepts_special_spellings_of_nan_and_infinity() {
        let text = "endheader\ntime a b c d e f g\n\
                    0 -nan +nan -nan(ind) 1.#QNAN -1.#IND 1.#INF -1.#INF\n\
                    1 Infinity -inf 1e400 -1e400 1e-400 +3 .5\n";
        let (s, _) = parse_ok(text);
        let first = s.row(0);
        assert!(first[..5].iter().all(|v| v.is_nan()), "{first:?}");
        assert_eq!(first[5], f64::INFINITY);
        assert_eq!(first[6], f64::NEG_INFINITY);
        assert_eq!(
            s.row(1),
            [
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                0.0,
                3.0,
                0.5
            ]
        );
        for bad in ["1.#", "nan(", "1.#FOO", "--1", "1,5", "0x10", "1e", "-"] {
            assert_eq!(parse_number(bad), None, "{bad}");
        }
    }

    #[test]
    fn no_data_rows_is_an_empty_table() {
        let (s, warnings) = parse_ok("endheader\ntime\tx\n");
        assert_eq!(s.n_rows(), 0);
        assert_eq!(s.labels, ["x"]);
        assert!(warnings.is_empty());
        let (s, _) = parse_ok("endheader\ntime\n0\n1\n");
        assert!(s.labels.is_empty());
        assert_eq!(s.time, [0.0, 1.0]);
        assert!(s.row(1).is_empty());
    }

    #[test]
    fn empty_input_is_an_error() {
        for text in ["", "\n", "   \r\n\r\n"] {
            let e = parse_err(text);
            assert_eq!(e.line, None);
            assert_mentions(&e.message, &["endheader"]);
        }
        assert_mentions(&parse_err("").message, &["empty"]);
    }

    #[test]
    fn missing_endheader_is_an_error() {
        let e = parse_err("Coordinates\nnRows=1\ntime\tx\n0\t1\n");
        assert_eq!(e.line, None);
        assert_mentions(&e.message, &["no 'endheader'", "4 lines"]);
        assert_eq!(
            e.to_string(),
            "test.sto: no 'endheader' line in 4 lines: this is not a storage file"
        );
    }

    #[test]
    fn missing_label_line_is_an_error() {
        let e = parse_err("title\nversion=1\nendheader\n\n  \n");
        assert_eq!(e.line, Some(3));
        assert_mentions(&e.message, &["no column labels"]);
        assert!(e.to_string().starts_with("test.sto:3: "), "{e}");
    }

    #[test]
    fn missing_time_column_is_an_error_listing_labels() {
        let e = parse_err("endheader\n\nknee\thip\tankle\ta\tb\tc\td\n1\t2\t3\t4\t5\t6\t7\n");
        assert_eq!(e.line, Some(3));
        assert_mentions(&e.message, &["no time column", "'knee', 'hip', 'ankle', 'a', 'b', ..."]);
        assert!(!e.message.contains("'c'"), "{}", e.message);
        // `time` that is not first does not count either.
        let e = parse_err("endheader\nx\ttime\n1\t2\n");
        assert_mentions(&e.message, &["no time column", "'x', 'time'"]);
    }

    #[test]
    fn duplicate_label_is_an_error_naming_both_columns() {
        let e = parse_err("h\nendheader\ntime\tknee\thip\tknee\n0\t1\t2\t3\n");
        assert_eq!(e.line, Some(3));
        assert_mentions(&e.message, &["duplicate column label 'knee'", "columns 2 and 4"]);
        let e = parse_err("endheader\ntime\ta\ttime\n0\t1\t2\n");
        assert_mentions(&e.message, &["'time'", "columns 1 and 3"]);
    }

    #[test]
    fn short_and_long_rows_are_errors() {
        let e = parse_err("endheader\ntime\ta\tb\n0\t1\t2\n0.1\t1\n0.2\t1\t2\n");
        assert_eq!(e.line, Some(4));
        assert_mentions(&e.message, &["expected 3 values", "time + 2 columns", "got 2"]);
        assert!(!e.message.contains("truncated"), "{}", e.message);
        let e = parse_err("endheader\ntime\ta\tb\n0\t1\t2\t3\n");
        assert_eq!(e.line, Some(3));
        assert_mentions(&e.message, &["expected 3 values", "got 4"]);
        assert_eq!(e.to_string(), "test.sto:3: expected 3 values (time + 2 columns), got 4");
    }

    #[test]
    fn truncated_file_is_an_error_naming_the_last_line() {
        let full = "endheader\ntime\ta\tb\tc\n0\t1\t2\t3\n0.1\t4\t5\t6\n";
        let cut = &full[..full.len() - 3]; // ends "0.1\t4\t5"
        let e = parse_err(cut);
        assert_eq!(e.line, Some(4));
        assert_mentions(&e.message, &["expected 4 values", "got 3", "truncated"]);
        // Cut inside a number: the fragment is not a number.
        let e = parse_err("endheader\ntime\ta\n0\t1\n0.1\t-1.2e");
        assert_eq!(e.line, Some(4));
        assert_mentions(&e.message, &["'a'", "'-1.2e'", "not a number"]);
    }

    #[test]
    fn bad_value_is_an_error_naming_column_and_text() {
        let e = parse_err("x\nendheader\ntime\tknee\thip\n0\t1\t2\n0.1\t1\tabc\n");
        assert_eq!(e.line, Some(5));
        assert_mentions(&e.message, &["column 'hip' (column 3)", "'abc' is not a number"]);
        let e = parse_err("endheader\ntime\tknee\n0,5\t1\n");
        assert_eq!(e.line, Some(3));
        assert_mentions(&e.message, &["'time'", "'0,5'"]);
        // Long garbage is shortened in the message.
        let long = "z".repeat(500);
        let e = parse_err(&format!("endheader\ntime\n{long}\n"));
        assert!(e.message.len() < 120, "{}", e.message);
    }

    #[test]
    fn non_finite_time_is_an_error() {
        for t in ["nan", "inf", "-1e999"] {
            let e = parse_err(&format!("endheader\ntime\ta\n0\t1\n{t}\t2\n"));
            assert_eq!(e.line, Some(4));
            assert_mentions(&e.message, &[t, "not a finite"]);
        }
    }

    #[test]
    fn non_increasing_time_is_a_warning_naming_the_line() {
        let text = "endheader\ntime\ta\n0\t1\n0.2\t1\n0.2\t1\n0.1\t1\n0.3\t1\n";
        let (s, warnings) = parse_ok(text);
        assert_eq!(s.n_rows(), 5);
        assert_eq!(warnings.len(), 2, "{warnings:?}");
        assert_eq!(warnings[0].line, Some(5));
        assert_mentions(&warnings[0].message, &["0.2", "line 4"]);
        assert_eq!(warnings[1].line, Some(6));
        assert_mentions(&warnings[1].message, &["0.1", "line 5"]);
        assert_eq!(s.warnings(), &warnings[..]);
        assert!(
            warnings[0]
                .to_string()
                .starts_with("test.sto:5: time 0.2 does not increase")
        );
    }

    #[test]
    fn many_time_warnings_are_summarised() {
        let mut text = String::from("endheader\ntime\n");
        for _ in 0..50 {
            text.push_str("1\n");
        }
        let (_, warnings) = parse_ok(&text);
        assert_eq!(warnings.len(), MAX_TIME_WARNINGS + 1);
        assert_eq!(warnings[MAX_TIME_WARNINGS].line, None);
        assert_mentions(&warnings[MAX_TIME_WARNINGS].message, &["39 more rows"]);
    }

    #[test]
    fn header_counts_that_disagree_are_warnings() {
        let text = "t\nnRows=5\nnColumns=4\nendheader\ntime\ta\n0\t1\n1\t2\n";
        let (s, warnings) = parse_ok(text);
        assert_eq!(s.n_rows(), 2);
        assert_eq!(warnings.len(), 2, "{warnings:?}");
        assert_eq!(warnings[0].line, Some(2));
        assert_mentions(&warnings[0].message, &["5 rows", "2 data rows"]);
        assert_eq!(warnings[1].line, Some(3));
        assert_mentions(&warnings[1].message, &["4 columns", "line 5", "has 2"]);
    }

    #[test]
    fn malformed_header_values_are_warnings() {
        let text = "nRows=lots\nnColumns=-3\ninDegrees=maybe\nendheader\ntime\n0\n";
        let (s, warnings) = parse_ok(text);
        assert_eq!(s.in_degrees, None);
        let lines: Vec<_> = warnings.iter().map(|w| w.line).collect();
        assert_eq!(lines, [Some(1), Some(2), Some(3)]);
        assert_mentions(&warnings[0].message, &["nRows", "'lots'"]);
        assert_mentions(&warnings[2].message, &["inDegrees", "'maybe'"]);
    }

    #[test]
    fn display_formats() {
        let e = StorageError::new("a.mot", Some(7), "bad");
        assert_eq!(e.to_string(), "a.mot:7: bad");
        assert_eq!(StorageError::new("a.mot", None, "bad").to_string(), "a.mot: bad");
        assert_eq!(StorageError::new("", Some(2), "bad").to_string(), "line 2: bad");
        assert_eq!(StorageWarning::new("", None, "odd").to_string(), "odd");
        let boxed: Box<dyn std::error::Error> = Box::new(e);
        assert_eq!(boxed.to_string(), "a.mot:7: bad");
    }

    #[test]
    fn never_panics_on_mangled_input() {
        // Every prefix of a valid file, and a stream of pseudo-random
        // printable junk, must give Ok or Err without panicking.
        for cut in 0..=SMALL.len() {
            let _ = Storage::parse(&SMALL[..cut], "prefix");
        }
        let alphabet = b"endheader time\t\n\r=0123456789.e-+naif#()x ";
        let mut rng = Lcg(7);
        for _ in 0..500 {
            let len = (rng.next() % 200) as usize;
            let junk: String = (0..len)
                .map(|_| char::from(alphabet[(rng.next() % alphabet.len() as u64) as usize]))
                .collect();
            let _ = Storage::parse(&junk, "junk");
            let _ = Storage::parse(&format!("endheader\ntime a\n{junk}"), "junk");
        }
        let huge = format!("endheader\ntime a\n0 1{}\n", "0".repeat(10_000));
        let (s, _) = parse_ok(&huge);
        assert_eq!(s.value(0, 0), f64::INFINITY);
    }

    #[test]
    fn new_and_push_row() {
        let mut s = Storage::new("made", vec!["a".into(), "b".into()]);
        assert_eq!(s.n_rows(), 0);
        assert_eq!(s.source(), "");
        s.push_row(0.0, &[1.0, 2.0]).expect("push");
        s.push_row(0.5, &[3.0, 4.0]).expect("push");
        assert_eq!(s.column(1), [2.0, 4.0]);
        assert_eq!(s.row(1), [3.0, 4.0]);
        assert_eq!(s.source_line_of_row(0), None);
        let e = s.push_row(1.0, &[1.0]).expect_err("too few values");
        assert_mentions(&e.message, &["expected 2", "got 1"]);
        let e = s.push_row(f64::NAN, &[1.0, 2.0]).expect_err("NaN time");
        assert_mentions(&e.message, &["not finite"]);
        assert_eq!(s.n_rows(), 2, "failed pushes change nothing");
    }

    #[test]
    fn push_row_repairs_shape_after_direct_edits() {
        let mut s = Storage::new("", vec!["a".into()]);
        s.push_row(0.0, &[1.0]).expect("push");
        s.labels.push("b".into());
        s.push_row(1.0, &[2.0, 3.0]).expect("push");
        assert!(s.value(0, 1).is_nan());
        assert_eq!(s.row(1), [2.0, 3.0]);
        // A grown `time` without data writes NaN rather than panicking.
        s.time.push(2.0);
        let (back, _) = parse_ok(&s.to_sto_string());
        assert_eq!(back.time, [0.0, 1.0, 2.0]);
        assert!(back.row(2).iter().all(|v| v.is_nan()));
    }

    #[test]
    fn writes_the_documented_layout() {
        let mut s = Storage::new("Coordinates", vec!["knee".into(), "hip".into()]);
        s.in_degrees = Some(true);
        s.metadata.push(("DataType".into(), "double".into()));
        s.metadata.push((String::new(), "Angles are in degrees.".into()));
        s.metadata.push(("nRows".into(), "99".into())); // reserved: skipped
        s.push_row(0.0, &[1.0, -0.25]).expect("push");
        s.push_row(0.01, &[1e-7, f64::NAN]).expect("push");
        s.push_row(1e20, &[f64::INFINITY, 12345.5]).expect("push");
        let expected = "\
Coordinates
version=1
nRows=3
nColumns=3
inDegrees=yes
DataType=double
Angles are in degrees.
endheader
time\tknee\thip
0\t1\t-0.25
0.01\t1e-7\tNaN
1e20\tinf\t12345.5
";
        assert_eq!(s.to_sto_string(), expected);
        let untitled = Storage::new("", Vec::new());
        assert_eq!(
            untitled.to_sto_string(),
            "version=1\nnRows=0\nnColumns=1\ninDegrees=no\nendheader\ntime\n"
        );
    }

    /// A tiny linear congruential generator, for reproducible test values.
    struct Lcg(u64);

    impl Lcg {
        fn next(&mut self) -> u64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (self.0 >> 11) ^ (self.0 << 53)
        }

        /// A finite f64 with random bits (all exponents, subnormals, -0).
        fn finite(&mut self) -> f64 {
            loop {
                let v = f64::from_bits(self.next() ^ (self.next() << 32));
                if v.is_finite() {
                    return v;
                }
            }
        }
    }

    fn assert_same_table(a: &Storage, b: &Storage) {
        assert_eq!(a.name, b.name);
        assert_eq!(a.in_degrees, b.in_degrees);
        assert_eq!(a.metadata, b.metadata);
        assert_eq!(a.labels, b.labels);
        assert_eq!(a.n_rows(), b.n_rows());
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.time), bits(&b.time), "time");
        for col in 0..a.labels.len() {
            let (x, y) = (a.column(col), b.column(col));
            for (row, (p, q)) in x.iter().zip(y).enumerate() {
                assert!(
                    p.to_bits() == q.to_bits() || (p.is_nan() && q.is_nan()),
                    "row {row} col {col}: {p:e} became {q:e}"
                );
            }
        }
    }

    #[test]
    fn round_trips_random_values_bit_for_bit() {
        let mut rng = Lcg(0x5eed);
        let labels: Vec<String> = (0..7).map(|i| format!("q{i}")).collect();
        let mut s = Storage::new("random", labels);
        s.in_degrees = Some(false);
        s.metadata.push(("DataType".into(), "double".into()));
        s.metadata.push(("note".into(), "a = b".into()));
        let mut t = -3.0;
        for row in 0..60 {
            t += (rng.next() % 1000) as f64 * 1e-4 + 1e-9;
            let mut values: Vec<f64> = (0..7).map(|_| rng.finite()).collect();
            // Ordinary magnitudes too, not only random exponents.
            values[0] = (rng.next() % 2_000_001) as f64 / 1000.0 - 1000.0;
            values[1] = (rng.next() as f64 / u64::MAX as f64 - 0.5) * 360.0;
            if row % 10 == 3 {
                values[2] = f64::NAN;
                values[3] = -0.0;
                values[4] = f64::MIN_POSITIVE / 8.0;
                values[5] = f64::MAX;
                values[6] = -f64::MIN_POSITIVE;
            }
            s.push_row(t, &values).expect("push");
        }
        let text = s.to_sto_string();
        let (back, warnings) = parse_ok(&text);
        assert!(warnings.is_empty(), "{warnings:?}");
        assert_same_table(&s, &back);
        assert!(back.value(3, 2).is_nan());
        assert!(back.value(3, 3).is_sign_negative());
        // Writing the parsed table again gives the same text.
        assert_eq!(back.to_sto_string(), text);
    }

    #[test]
    fn round_trips_parsed_files() {
        let (s, _) = parse_ok(SMALL);
        let (back, _) = parse_ok(&s.to_sto_string());
        assert_same_table(&s, &back);
    }

    #[test]
    fn write_reports_the_path_on_failure() {
        let s = Storage::new("x", Vec::new());
        let path = std::env::temp_dir()
            .join(format!("sinew-no-such-dir-{}", std::process::id()))
            .join("out.sto");
        let e = s.write(&path).expect_err("missing directory");
        assert_eq!(e.source, path.display().to_string());
        assert_mentions(&e.message, &["cannot write file"]);
    }
}
