//! Reading the runs' CSV files back: a header and columns, numeric (`load.csv`,
//! `robots.csv`, `trials.csv`) or as text (`sweep.csv`, whose cells may be empty or quoted).

use super::{FigureError, err};
use std::path::Path;

/// A CSV file as columns.
#[derive(Debug, Clone, Default)]
pub struct CsvTable {
    /// Where it was read from (for messages).
    pub path: String,
    /// Column names.
    pub header: Vec<String>,
    /// Numeric columns (NaN where a cell is not a number).
    numbers: Vec<Vec<f64>>,
    /// Text columns.
    texts: Vec<Vec<String>>,
}

/// Splits one CSV line, honouring double quotes (`""` inside quotes is a quote).
pub fn split_csv_line(line: &str) -> Vec<String> {
    let mut cells = Vec::new();
    let mut cell = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cell.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => cells.push(std::mem::take(&mut cell)),
            _ => cell.push(c),
        }
    }
    cells.push(cell);
    cells
}

fn read(path: &Path, text_columns: bool) -> Result<CsvTable, FigureError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| err(format!("{shown}: cannot read: {e}")))?;
    let mut lines = text.lines();
    let header: Vec<String> = split_csv_line(lines.next().ok_or_else(|| err(format!("{shown}: empty file")))?);
    let n = header.len();
    let mut table = CsvTable { path: shown.clone(), header, ..CsvTable::default() };
    if text_columns {
        table.texts = vec![Vec::new(); n];
    } else {
        table.numbers = vec![Vec::new(); n];
    }
    for (k, line) in lines.enumerate() {
        if line.is_empty() {
            continue;
        }
        let cells = split_csv_line(line);
        if cells.len() != n {
            return Err(err(format!("{shown}:{}: {} cells, the header has {n}", k + 2, cells.len())));
        }
        for (c, cell) in cells.into_iter().enumerate() {
            if text_columns {
                table.texts[c].push(cell);
            } else {
                table.numbers[c].push(cell.parse().unwrap_or(f64::NAN));
            }
        }
    }
    Ok(table)
}

/// Reads a numeric CSV file.
pub fn read_csv(path: &Path) -> Result<CsvTable, FigureError> {
    read(path, false)
}

/// Reads a CSV file as text cells.
pub fn read_text_csv(path: &Path) -> Result<CsvTable, FigureError> {
    read(path, true)
}

impl CsvTable {
    fn index(&self, name: &str) -> Result<usize, FigureError> {
        self.header.iter().position(|h| h == name).ok_or_else(|| err(format!("{}: no column '{name}'", self.path)))
    }

    /// A numeric column (from [`read_csv`]).
    pub fn column(&self, name: &str) -> Result<&[f64], FigureError> {
        let i = self.index(name)?;
        self.numbers.get(i).map(|c| c.as_slice()).ok_or_else(|| err(format!("{}: read as text", self.path)))
    }

    /// A text column (from [`read_text_csv`]); empty if there is no such column.
    pub fn text(&self, name: &str) -> Vec<&str> {
        match self.index(name) {
            Ok(i) => self.texts.get(i).map(|c| c.iter().map(|s| s.as_str()).collect()).unwrap_or_default(),
            Err(_) => Vec::new(),
        }
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        match (self.numbers.first(), self.texts.first()) {
            (Some(c), _) => c.len(),
            (None, Some(c)) => c.len(),
            (None, None) => 0,
        }
    }
}
