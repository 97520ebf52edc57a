//! Reading and writing CSV tables of numbers: the first column is time in seconds, a header row
//! names the columns. Errors name the line and the column so that a person can fix the file.

use std::path::Path;

use thiserror::Error;

use crate::dmp::{DmpError, Trajectory};

/// What is wrong with a CSV table. Line numbers count from 1 and include the header line.
#[derive(Debug, Error, PartialEq)]
pub enum CsvError {
    #[error("{path}: cannot read the file: {reason}")]
    Unreadable { path: String, reason: String },
    #[error("{path}: the file is empty; expected a header row such as t,x,y")]
    Empty { path: String },
    #[error("{path}: the header needs a time column and at least one data column")]
    TooFewColumns { path: String },
    #[error("{path}: line {line} has {got} cells, the header has {expected}")]
    Ragged {
        path: String,
        line: usize,
        got: usize,
        expected: usize,
    },
    #[error("{path}: line {line}, column '{column}': '{value}' is not a number")]
    NotANumber {
        path: String,
        line: usize,
        column: String,
        value: String,
    },
    #[error("{path}: line {line}, column '{column}': {value} is not a finite number")]
    NotFinite {
        path: String,
        line: usize,
        column: String,
        value: String,
    },
    #[error("{path}: line {line}: time {current} s does not increase after {previous} s")]
    TimeNotIncreasing {
        path: String,
        line: usize,
        previous: f64,
        current: f64,
    },
    #[error("{path}: {got} data rows, at least {needed} are needed")]
    TooFewRows {
        path: String,
        got: usize,
        needed: usize,
    },
    #[error("{path}: {source}")]
    Invalid { path: String, source: DmpError },
}

/// Reads a trajectory from a CSV file.
pub fn read_trajectory(path: &Path) -> Result<Trajectory, CsvError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| CsvError::Unreadable {
        path: name.clone(),
        reason: e.to_string(),
    })?;
    parse_trajectory(&text, &name)
}

/// Parses a trajectory from CSV text; `source` names it in errors.
pub fn parse_trajectory(text: &str, source: &str) -> Result<Trajectory, CsvError> {
    let path = source.to_string();
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let mut records = reader.records();
    let header = match records.next() {
        Some(Ok(h)) => h,
        Some(Err(e)) => {
            return Err(CsvError::Unreadable {
                path,
                reason: e.to_string(),
            })
        }
        None => return Err(CsvError::Empty { path }),
    };
    let names: Vec<String> = header.iter().map(|s| s.to_string()).collect();
    if names.len() < 2 {
        return Err(CsvError::TooFewColumns { path });
    }
    let mut times = Vec::new();
    let mut columns = vec![Vec::new(); names.len() - 1];
    for (i, record) in records.enumerate() {
        let line = i + 2;
        let record = record.map_err(|e| CsvError::Unreadable {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        if record.iter().all(|c| c.is_empty()) {
            continue;
        }
        if record.len() != names.len() {
            return Err(CsvError::Ragged {
                path,
                line,
                got: record.len(),
                expected: names.len(),
            });
        }
        for (j, cell) in record.iter().enumerate() {
            let value: f64 = cell.parse().map_err(|_| CsvError::NotANumber {
                path: path.clone(),
                line,
                column: names[j].clone(),
                value: cell.to_string(),
            })?;
            if !value.is_finite() {
                return Err(CsvError::NotFinite {
                    path,
                    line,
                    column: names[j].clone(),
                    value: cell.to_string(),
                });
            }
            if j == 0 {
                if let Some(&previous) = times.last() {
                    if value <= previous {
                        return Err(CsvError::TimeNotIncreasing {
                            path,
                            line,
                            previous,
                            current: value,
                        });
                    }
                }
                times.push(value);
            } else {
                columns[j - 1].push(value);
            }
        }
    }
    let needed = crate::dmp::trajectory::MIN_SAMPLES;
    if times.len() < needed {
        return Err(CsvError::TooFewRows {
            path,
            got: times.len(),
            needed,
        });
    }
    Trajectory::new(names[1..].to_vec(), times, columns)
        .map_err(|source| CsvError::Invalid { path, source })
}

/// Writes a header and columns (time first) as CSV text.
pub fn write_columns(names: &[String], times: &[f64], columns: &[&[f64]]) -> String {
    let mut out = String::with_capacity(times.len() * (columns.len() + 1) * 12);
    out.push('t');
    for n in names {
        out.push(',');
        out.push_str(n);
    }
    out.push('\n');
    for (k, t) in times.iter().enumerate() {
        out.push_str(&format_number(*t));
        for c in columns {
            out.push(',');
            out.push_str(&format_number(c[k]));
        }
        out.push('\n');
    }
    out
}

/// Shortest text that reads back to the same `f64`.
fn format_number(v: f64) -> String {
    format!("{v}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(rows: usize) -> String {
        let mut s = String::from("t,x\n");
        for k in 0..rows {
            s.push_str(&format!("{},{}\n", k as f64 * 0.01, k));
        }
        s
    }

    #[test]
    fn errors_name_the_line_and_column() {
        let mut bad = table(12);
        bad = bad.replacen("0.03,3", "0.03,abc", 1);
        assert_eq!(
            parse_trajectory(&bad, "f.csv").unwrap_err().to_string(),
            "f.csv: line 5, column 'x': 'abc' is not a number"
        );
        let ragged = table(12).replacen("0.03,3", "0.03,3,4", 1);
        assert!(matches!(
            parse_trajectory(&ragged, "f.csv"),
            Err(CsvError::Ragged {
                line: 5,
                got: 3,
                ..
            })
        ));
        let nan = table(12).replacen("0.03,3", "0.03,NaN", 1);
        assert!(matches!(
            parse_trajectory(&nan, "f.csv"),
            Err(CsvError::NotFinite { line: 5, .. })
        ));
        let back = table(12).replacen("0.03,3", "0.01,3", 1);
        assert!(matches!(
            parse_trajectory(&back, "f.csv"),
            Err(CsvError::TimeNotIncreasing { line: 5, .. })
        ));
        assert!(matches!(
            parse_trajectory(&table(5), "f.csv"),
            Err(CsvError::TooFewRows { got: 5, .. })
        ));
        assert!(matches!(
            parse_trajectory("", "f.csv"),
            Err(CsvError::Empty { .. })
        ));
    }

    #[test]
    fn round_trips() {
        let t = parse_trajectory(&table(12), "f.csv").unwrap();
        let text = write_columns(&t.names, &t.times, &[&t.columns[0]]);
        assert_eq!(parse_trajectory(&text, "g.csv").unwrap(), t);
    }
}
