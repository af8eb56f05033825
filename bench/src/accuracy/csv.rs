//! A minimal CSV writer (header fixed at creation; fields quoted when needed).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

pub struct Csv {
    out: BufWriter<File>,
    columns: usize,
}

/// One field: numbers in full precision, text quoted if it holds a separator.
pub enum Field {
    F(f64),
    I(i64),
    S(String),
}

impl From<f64> for Field {
    fn from(x: f64) -> Field {
        Field::F(x)
    }
}
impl From<u64> for Field {
    fn from(x: u64) -> Field {
        Field::I(x as i64)
    }
}
impl From<usize> for Field {
    fn from(x: usize) -> Field {
        Field::I(x as i64)
    }
}
impl From<i64> for Field {
    fn from(x: i64) -> Field {
        Field::I(x)
    }
}
impl From<u32> for Field {
    fn from(x: u32) -> Field {
        Field::I(x as i64)
    }
}
impl From<bool> for Field {
    fn from(x: bool) -> Field {
        Field::I(x as i64)
    }
}
impl From<&str> for Field {
    fn from(x: &str) -> Field {
        Field::S(x.to_string())
    }
}
impl From<String> for Field {
    fn from(x: String) -> Field {
        Field::S(x)
    }
}
impl From<Option<u64>> for Field {
    fn from(x: Option<u64>) -> Field {
        match x {
            Some(v) => Field::I(v as i64),
            None => Field::S(String::new()),
        }
    }
}

impl Csv {
    pub fn create(path: &Path, header: &[&str]) -> std::io::Result<Csv> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let mut out = BufWriter::new(File::create(path)?);
        writeln!(out, "{}", header.join(","))?;
        Ok(Csv { out, columns: header.len() })
    }

    pub fn row(&mut self, fields: Vec<Field>) -> std::io::Result<()> {
        assert_eq!(fields.len(), self.columns, "CSV row with {} fields for {} columns", fields.len(), self.columns);
        let text: Vec<String> = fields
            .into_iter()
            .map(|f| match f {
                Field::F(x) if x.is_nan() => "nan".to_string(),
                Field::F(x) => format!("{x:e}"),
                Field::I(i) => i.to_string(),
                Field::S(s) if s.contains([',', '"', '\n']) => format!("\"{}\"", s.replace('"', "\"\"").replace('\n', " ")),
                Field::S(s) => s,
            })
            .collect();
        writeln!(self.out, "{}", text.join(","))
    }

    pub fn finish(mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}
