//! `--format parquet`: each CSV table of a result directory also as Apache Parquet (one file per
//! table, the same columns and values; pandas, polars and MATLAB's `parquetread` read them
//! directly). Made from the CSV just written, in two streaming passes, so that both files say
//! the same thing whatever the table's size: the first finds each column's type (INT64 for a
//! counter or index column, [`integer_column`], whose every value is an integer; DOUBLE when
//! every value is a number; UTF8 otherwise; an empty field is a null), the second writes row groups of [`ROW_GROUP_ROWS`] rows, Snappy-compressed.

use parquet::basic::Compression;
use parquet::data_type::{ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use std::path::Path;
use std::sync::Arc;

/// Rows per row group: 65 536 rows of stats.csv are ~3 MB before compression.
pub const ROW_GROUP_ROWS: usize = 65_536;

/// A column's Parquet type.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Int,
    Double,
    Text,
}

/// Values of one column within a row group: per row, `None` for an empty field.
enum Values {
    Int(Vec<Option<i64>>),
    Double(Vec<Option<f64>>),
    Text(Vec<Option<ByteArray>>),
}

/// Columns that count or index (INT64 in Parquet): `count`, `excluded`, `run`, `point`,
/// `step` and the per-estimator `*_diverged` flags; every other number is a DOUBLE, also when
/// a table's values happen to be whole (`t_s` of a 1-s log).
pub fn integer_column(name: &str) -> bool {
    matches!(name, "count" | "excluded" | "run" | "point" | "step") || name.ends_with("_diverged")
}

fn kinds(csv_path: &Path) -> anyhow::Result<(Vec<String>, Vec<Kind>)> {
    let mut r = csv::Reader::from_path(csv_path)?;
    let header: Vec<String> = r.headers()?.iter().map(str::to_string).collect();
    let mut kinds: Vec<Kind> =
        header.iter().map(|h| if integer_column(h) { Kind::Int } else { Kind::Double }).collect();
    let mut rec = csv::StringRecord::new();
    while r.read_record(&mut rec)? {
        for (k, v) in kinds.iter_mut().zip(rec.iter()) {
            if v.is_empty() || *k == Kind::Text {
                continue;
            }
            if *k == Kind::Int && v.parse::<i64>().is_err() {
                *k = Kind::Double;
            }
            if *k == Kind::Double && v.parse::<f64>().is_err() {
                *k = Kind::Text;
            }
        }
    }
    Ok((header, kinds))
}

/// Write `parquet_path` (atomically, as every output file) with the table of `csv_path`.
pub fn csv_to_parquet(csv_path: &Path, parquet_path: &Path) -> anyhow::Result<()> {
    let (header, kinds) = kinds(csv_path)?;
    use parquet::basic::{LogicalType, Repetition, Type as Physical};
    use parquet::schema::types::Type;
    let mut fields = Vec::with_capacity(header.len());
    for (h, k) in header.iter().zip(&kinds) {
        let (t, logical) = match k {
            Kind::Int => (Physical::INT64, None),
            Kind::Double => (Physical::DOUBLE, None),
            Kind::Text => (Physical::BYTE_ARRAY, Some(LogicalType::String)),
        };
        fields.push(Arc::new(
            Type::primitive_type_builder(h, t)
                .with_repetition(Repetition::OPTIONAL)
                .with_logical_type(logical)
                .build()?,
        ));
    }
    let schema = Arc::new(Type::group_type_builder("attmc").with_fields(fields).build()?);
    let props = Arc::new(WriterProperties::builder().set_compression(Compression::SNAPPY).build());
    super::write_file(parquet_path, |f| {
        let mut w = SerializedFileWriter::new(f, schema, props)?;
        let mut r = csv::Reader::from_path(csv_path)?;
        let mut rec = csv::StringRecord::new();
        let fresh = || -> Vec<Values> {
            kinds
                .iter()
                .map(|k| match k {
                    Kind::Int => Values::Int(Vec::new()),
                    Kind::Double => Values::Double(Vec::new()),
                    Kind::Text => Values::Text(Vec::new()),
                })
                .collect()
        };
        let mut cols = fresh();
        let mut rows = 0;
        loop {
            let more = r.read_record(&mut rec)?;
            if more {
                for (c, v) in cols.iter_mut().zip(rec.iter()) {
                    let present = !v.is_empty();
                    // The types were found by parsing every value, so these parses succeed.
                    match c {
                        Values::Int(x) => x.push(present.then(|| v.parse().unwrap_or_default())),
                        Values::Double(x) => x.push(present.then(|| v.parse().unwrap_or(f64::NAN))),
                        Values::Text(x) => x.push(present.then(|| ByteArray::from(v))),
                    }
                }
                rows += 1;
            }
            if rows == ROW_GROUP_ROWS || (!more && rows > 0) {
                let mut g = w.next_row_group()?;
                for c in &cols {
                    let mut cw = g
                        .next_column()?
                        .ok_or_else(|| anyhow::anyhow!("parquet: fewer columns than the header"))?;
                    match c {
                        Values::Int(x) => write_optional::<Int64Type>(&mut cw, x)?,
                        Values::Double(x) => write_optional::<DoubleType>(&mut cw, x)?,
                        Values::Text(x) => write_optional::<ByteArrayType>(&mut cw, x)?,
                    }
                    cw.close()?;
                }
                g.close()?;
                cols = fresh();
                rows = 0;
            }
            if !more {
                break;
            }
        }
        w.close()?;
        Ok(())
    })
}

/// The output formats of a result's tables (`--format`): CSV always (merge, resume and the
/// report read it), Parquet as well when asked for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Formats {
    /// Also write each table as `<name>.parquet`.
    pub parquet: bool,
}

impl Formats {
    /// Parse a `--format` list: `csv`, or `csv,parquet`.
    pub fn parse(text: &str) -> Result<Formats, String> {
        let mut f = Formats::default();
        let mut csv = false;
        for w in text.split(',').map(str::trim) {
            match w {
                "csv" => csv = true,
                "parquet" => f.parquet = true,
                _ => return Err(format!("--format: unknown format `{w}` (expected csv or parquet)")),
            }
        }
        if !csv {
            return Err(format!(
                "--format {text}: csv is always written (merge, --resume and the report read it); give csv,parquet"
            ));
        }
        Ok(f)
    }

    /// Write `<name>.parquet` beside each `<name>.csv` of `tables` in `dir` when Parquet is
    /// asked for; returns the files written.
    pub fn write(&self, dir: &Path, tables: &[&str]) -> anyhow::Result<Vec<String>> {
        let mut files = Vec::new();
        if !self.parquet {
            return Ok(files);
        }
        for t in tables {
            let name = format!("{t}.parquet");
            csv_to_parquet(&dir.join(format!("{t}.csv")), &dir.join(&name))?;
            files.push(name);
        }
        Ok(files)
    }
}

/// One optional column chunk: the present values, and a definition level per row (1 present,
/// 0 null).
fn write_optional<T: parquet::data_type::DataType>(
    cw: &mut parquet::file::writer::SerializedColumnWriter<'_>,
    x: &[Option<T::T>],
) -> anyhow::Result<()>
where
    T::T: Clone,
{
    let values: Vec<T::T> = x.iter().flatten().cloned().collect();
    let levels: Vec<i16> = x.iter().map(|v| i16::from(v.is_some())).collect();
    cw.typed::<T>().write_batch(&values, Some(&levels), None)?;
    Ok(())
}

/// A Parquet table read back with the crate: its column names, and per row each field as text
/// (a null empty, an integer in decimal, a double in Rust's shortest exact form, a string as
/// it is), to compare with the CSV it was made from.
pub fn read_rows(p: &Path) -> anyhow::Result<(Vec<String>, Vec<Vec<String>>)> {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;
    let r = SerializedFileReader::new(std::fs::File::open(p)?)?;
    let names =
        r.metadata().file_metadata().schema_descr().columns().iter().map(|c| c.name().to_string()).collect();
    let mut rows = Vec::new();
    for row in r.get_row_iter(None)? {
        let row = row?;
        let mut out = Vec::new();
        for (_, f) in row.get_column_iter() {
            out.push(match f {
                Field::Null => String::new(),
                Field::Long(v) => v.to_string(),
                Field::Double(v) => format!("{v:e}"),
                Field::Str(s) => s.clone(),
                other => anyhow::bail!("{}: unexpected field {other:?}", p.display()),
            });
        }
        rows.push(out);
    }
    Ok((names, rows))
}

#[cfg(test)]
mod tests {
    use super::*;
    use parquet::file::reader::{FileReader, SerializedFileReader};

    fn read_back(p: &Path) -> Vec<Vec<String>> {
        read_rows(p).unwrap().1
    }

    #[test]
    fn format_lists_are_checked() {
        assert_eq!(Formats::parse("csv"), Ok(Formats { parquet: false }));
        assert_eq!(Formats::parse("csv,parquet"), Ok(Formats { parquet: true }));
        assert!(Formats::parse("parquet").unwrap_err().contains("csv is always written"));
        assert!(Formats::parse("csv,xlsx").unwrap_err().contains("unknown format `xlsx`"));
    }

    #[test]
    fn a_table_round_trips_with_its_types_and_nulls() {
        let d = tempfile::tempdir().unwrap();
        let csv = d.path().join("t.csv");
        let mut text = String::from("t_s,estimator,count,mean,note[0],run\n");
        // More rows than a row group, values that need every digit, NaN, ±∞ and empty fields.
        for i in 0..(ROW_GROUP_ROWS + 7) {
            let mean = match i % 5 {
                0 => String::new(),
                1 => "NaN".into(),
                2 => "inf".into(),
                3 => format!("{:e}", (i as f64).sqrt() * -1e-300),
                _ => format!("{:e}", 1.0 / (i as f64 + 0.1)),
            };
            text += &format!("{},kf,{},{mean},{},{}\n", i / 10, i, if i % 2 == 0 { "" } else { "x" }, i % 3);
        }
        std::fs::write(&csv, &text).unwrap();
        let pq = d.path().join("t.parquet");
        csv_to_parquet(&csv, &pq).unwrap();
        let back = read_back(&pq);
        let mut r = csv::Reader::from_path(&csv).unwrap();
        let want: Vec<Vec<String>> =
            r.records().map(|rec| rec.unwrap().iter().map(str::to_string).collect()).collect();
        assert_eq!(back.len(), want.len());
        for (b, w) in back.iter().zip(&want) {
            for (x, y) in b.iter().zip(w) {
                // Numbers compare as numbers (the CSV writes `0.1`, `{:e}` gives `1e-1`).
                match (x.parse::<f64>(), y.parse::<f64>()) {
                    (Ok(a), Ok(c)) => assert!(a == c || (a.is_nan() && c.is_nan()), "{a} vs {c}"),
                    _ => assert_eq!(x, y),
                }
            }
        }
        let r = SerializedFileReader::new(std::fs::File::open(&pq).unwrap()).unwrap();
        let md = r.metadata().file_metadata();
        let names: Vec<&str> = md.schema_descr().columns().iter().map(|c| c.name()).collect();
        assert_eq!(names, ["t_s", "estimator", "count", "mean", "note[0]", "run"], "the CSV's names");
        let types: Vec<_> = md.schema_descr().columns().iter().map(|c| c.physical_type()).collect();
        use parquet::basic::Type as T;
        // t_s is whole here, and still a DOUBLE.
        assert_eq!(types, [T::DOUBLE, T::BYTE_ARRAY, T::INT64, T::DOUBLE, T::BYTE_ARRAY, T::INT64]);
    }
}
