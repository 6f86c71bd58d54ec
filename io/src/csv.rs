//! CSV files with a header line, flushed after every row so that a run that
//! stops loses nothing it has reported.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

pub struct CsvWriter {
    path: PathBuf,
    out: BufWriter<File>,
    columns: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: row has {got} values, header has {want}")]
    Width { path: String, got: usize, want: usize },
    #[error(
        "{path}: its columns are `{found}`, this run writes `{expected}` (did the case or the program's version change since the checkpoint?); move the file away and resume again to start a new one from the checkpoint's time"
    )]
    Header { path: String, found: String, expected: String },
}

impl CsvWriter {
    /// Creates `path` (truncating) and writes the header.
    pub fn create(path: &Path, header: &[&str]) -> Result<Self, CsvError> {
        let io = |source| CsvError::Io { path: path.display().to_string(), source };
        let f = File::create(path).map_err(io)?;
        let mut w = CsvWriter { path: path.to_path_buf(), out: BufWriter::new(f), columns: header.len() };
        writeln!(w.out, "{}", header.join(",")).map_err(io)?;
        w.out.flush().map_err(io)?;
        Ok(w)
    }

    /// Reopens an existing file of a run being resumed: keeps the header and
    /// the rows whose first column is ≤ `t_max` (rows written after the
    /// checkpoint the run restarts from are dropped, so none is duplicated),
    /// rewrites the file atomically and appends from there. A missing file is
    /// created as by [`CsvWriter::create`]; one with another header is
    /// refused ([`CsvError::Header`]), not appended to with rows of another
    /// width.
    pub fn resume(path: &Path, header: &[&str], t_max: f64) -> Result<Self, CsvError> {
        let io = |source| CsvError::Io { path: path.display().to_string(), source };
        let text = match std::fs::read_to_string(path) {
            Ok(t) if !t.is_empty() => t,
            Ok(_) => return Self::create(path, header),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Self::create(path, header),
            Err(e) => return Err(io(e)),
        };
        let expected = header.join(",");
        let found = text.lines().next().unwrap_or("");
        if found != expected {
            return Err(CsvError::Header { path: path.display().to_string(), found: found.to_string(), expected });
        }
        let mut kept = format!("{expected}\n");
        for line in text.lines().skip(1) {
            let first = line.split(',').next().and_then(|v| v.parse::<f64>().ok());
            if first.is_some_and(|t| t <= t_max) {
                kept.push_str(line);
                kept.push('\n');
            }
        }
        let tmp = path.with_extension("csv.tmp");
        std::fs::write(&tmp, kept).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)?;
        let f = std::fs::OpenOptions::new().append(true).open(path).map_err(io)?;
        Ok(CsvWriter { path: path.to_path_buf(), out: BufWriter::new(f), columns: header.len() })
    }

    /// Writes one row of numbers (shortest round-trip representation) and flushes.
    pub fn row(&mut self, values: &[f64]) -> Result<(), CsvError> {
        self.write(None, values)
    }

    /// Writes one row whose first column is the text `label` (a name without
    /// commas, quotes or line breaks), then numbers as [`CsvWriter::row`].
    pub fn labelled_row(&mut self, label: &str, values: &[f64]) -> Result<(), CsvError> {
        self.write(Some(label), values)
    }

    fn write(&mut self, label: Option<&str>, values: &[f64]) -> Result<(), CsvError> {
        let got = values.len() + usize::from(label.is_some());
        if got != self.columns {
            return Err(CsvError::Width { path: self.path.display().to_string(), got, want: self.columns });
        }
        let io = |source| CsvError::Io { path: self.path.display().to_string(), source };
        let mut line: Vec<String> = label.map(|l| l.replace([',', '"', '\n', '\r'], "_")).into_iter().collect();
        line.extend(values.iter().map(|v| format!("{v:e}")));
        writeln!(self.out, "{}", line.join(",")).map_err(io)?;
        self.out.flush().map_err(io)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_header_and_rows() {
        let dir = std::env::temp_dir().join(format!("sphfsi-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.csv");
        let mut w = CsvWriter::create(&p, &["t", "u"]).unwrap();
        w.row(&[0.5, -1.25e-5]).unwrap();
        assert!(w.row(&[1.0]).is_err());
        let s = std::fs::read_to_string(&p).unwrap();
        assert_eq!(s, "t,u\n5e-1,-1.25e-5\n");
        let back: Vec<f64> = s.lines().nth(1).unwrap().split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(back, vec![0.5, -1.25e-5]);
        w.row(&[0.75, 1.0]).unwrap();
        w.row(&[1.0, 2.0]).unwrap();
        drop(w);
        // Resuming from t = 0.75 drops the row at t = 1 and appends after 0.75.
        let mut w = CsvWriter::resume(&p, &["t", "u"], 0.75).unwrap();
        w.row(&[1.0, 3.0]).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "t,u\n5e-1,-1.25e-5\n7.5e-1,1e0\n1e0,3e0\n");
        drop(w);
        // Another header is refused and the file left as it was.
        let e = CsvWriter::resume(&p, &["t", "u", "v"], 0.75).err().unwrap();
        assert!(matches!(e, CsvError::Header { .. }), "{e}");
        assert!(e.to_string().contains("`t,u`") && e.to_string().contains("`t,u,v`"), "{e}");
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "t,u\n5e-1,-1.25e-5\n7.5e-1,1e0\n1e0,3e0\n");
    }

    #[test]
    fn labelled_rows_name_their_first_column() {
        let dir = std::env::temp_dir().join(format!("sphfsi-csv-label-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("b.csv");
        let mut w = CsvWriter::create(&p, &["solver", "error"]).unwrap();
        w.labelled_row("cg", &[2.5e-3]).unwrap();
        // A comma in a label would shift the columns: it is replaced.
        w.labelled_row("a,b", &[1.0]).unwrap();
        assert!(w.labelled_row("cg", &[1.0, 2.0]).is_err());
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "solver,error\ncg,2.5e-3\na_b,1e0\n");
    }
}
