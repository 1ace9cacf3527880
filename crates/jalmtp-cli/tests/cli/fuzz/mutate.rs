// Mutations of the fuzz campaign: seeded byte-level and text-level edits, and named edits of
// the record batches of a parquet file.

use std::fs;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{Array, ArrayRef, Float64Array, Int64Array, RecordBatch, cast::AsArray};
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use super::Rng;

/// A named edit of a record batch (one mutation of a parquet input).
pub(super) type BatchEdit = Box<dyn Fn(&RecordBatch) -> RecordBatch>;

/// A seeded byte-level mutation of `bytes`: flips, truncation, insertion, zeroing or
/// duplication of a range. Never returns the input unchanged.
pub(super) fn mutate_bytes(rng: &mut Rng, bytes: &[u8]) -> (String, Vec<u8>) {
    let n = bytes.len().max(1);
    let mut out = bytes.to_vec();
    let desc = match rng.below(5) {
        0 => {
            let k = 1 + rng.below(8);
            for _ in 0..k {
                let i = rng.below(n).min(out.len().saturating_sub(1));
                out[i] ^= 1 + (rng.next() % 255) as u8;
            }
            format!("{k} byte flip(s)")
        }
        1 => {
            let len = rng.below(n);
            out.truncate(len);
            format!("truncated to {len} of {n} bytes")
        }
        2 => {
            let at = rng.below(n);
            let k = 1 + rng.below(64);
            let junk: Vec<u8> = (0..k).map(|_| rng.next() as u8).collect();
            out.splice(at..at, junk);
            format!("{k} random bytes inserted at {at}")
        }
        3 => {
            let at = rng.below(n);
            let k = (1 + rng.below(256)).min(out.len() - at);
            out[at..at + k].fill(0);
            // Zeroing zeros is no mutation: flip one byte as well.
            out[at] ^= 0x5a;
            format!("{k} bytes zeroed at {at}")
        }
        _ => {
            let at = rng.below(n);
            let k = (1 + rng.below(256)).min(out.len() - at);
            let chunk = out[at..at + k].to_vec();
            out.splice(at..at, chunk);
            format!("{k} bytes duplicated at {at}")
        }
    };
    (desc, out)
}

/// Replacement values for a number in a text format.
const BAD_NUMBERS: [&str; 10] = [
    "NaN",
    "1e300",
    "-1.7e308",
    "1000000000000",
    "-1",
    "abc",
    "\"\"",
    "null",
    "1e999",
    "0",
];

/// A seeded edit of a text format: a number replaced by a bad one, a character of a key
/// changed, a `<` dropped, or a byte-level mutation.
pub(super) fn mutate_text(rng: &mut Rng, text: &str) -> (String, Vec<u8>) {
    let b = text.as_bytes();
    match rng.below(4) {
        0 => {
            // Find a number at a random place.
            let start = rng.below(b.len());
            if let Some(i) = (start..b.len()).find(|&i| b[i].is_ascii_digit()) {
                let mut j = i;
                while j < b.len() && (b[j].is_ascii_digit() || b[j] == b'.' || b[j] == b'e') {
                    j += 1;
                }
                let v = BAD_NUMBERS[rng.below(BAD_NUMBERS.len())];
                let mut out = b[..i].to_vec();
                out.extend_from_slice(v.as_bytes());
                out.extend_from_slice(&b[j..]);
                return (format!("number at {i} -> {v}"), out);
            }
            mutate_bytes(rng, b)
        }
        1 => {
            let start = rng.below(b.len());
            if let Some(i) = (start..b.len()).find(|&i| b[i].is_ascii_lowercase()) {
                let mut out = b.to_vec();
                out[i] = if out[i] == b'z' { b'a' } else { out[i] + 1 };
                return (format!("letter at {i} changed"), out);
            }
            mutate_bytes(rng, b)
        }
        2 => {
            let start = rng.below(b.len());
            if let Some(i) = (start..b.len()).find(|&i| b[i] == b'<' || b[i] == b'{') {
                let mut out = b.to_vec();
                out.remove(i);
                return (format!("`{}` at {i} removed", b[i] as char), out);
            }
            mutate_bytes(rng, b)
        }
        _ => mutate_bytes(rng, b),
    }
}

/// Rewrites a parquet file with `edit` applied to every record batch (columns by name).
pub(super) fn rewrite_parquet(src: &Path, dst: &Path, edit: &dyn Fn(&RecordBatch) -> RecordBatch) {
    let bytes = bytes::Bytes::from(fs::read(src).unwrap());
    let reader = ParquetRecordBatchReaderBuilder::try_new(bytes)
        .unwrap()
        .build()
        .unwrap();
    let batches: Vec<RecordBatch> = reader.map(|b| edit(&b.unwrap())).collect();
    let mut w =
        ArrowWriter::try_new(fs::File::create(dst).unwrap(), batches[0].schema(), None).unwrap();
    for b in &batches {
        w.write(b).unwrap();
    }
    w.close().unwrap();
}

/// `batch` with column `name` replaced by `f(old column)`; the schema follows the new type.
pub(super) fn with_column(
    batch: &RecordBatch,
    name: &str,
    f: &dyn Fn(&ArrayRef) -> ArrayRef,
) -> RecordBatch {
    let schema = batch.schema();
    let i = schema.index_of(name).unwrap();
    let mut cols: Vec<ArrayRef> = batch.columns().to_vec();
    cols[i] = f(&cols[i]);
    let mut fields: Vec<arrow_schema::Field> =
        schema.fields().iter().map(|f| f.as_ref().clone()).collect();
    fields[i] = arrow_schema::Field::new(name, cols[i].data_type().clone(), true);
    RecordBatch::try_new(Arc::new(arrow_schema::Schema::new(fields)), cols).unwrap()
}

pub(super) fn set_f64(row: usize, v: f64) -> impl Fn(&ArrayRef) -> ArrayRef {
    move |a: &ArrayRef| {
        let a = arrow_cast::cast(a, &arrow_schema::DataType::Float64).unwrap();
        let mut vals: Vec<f64> = a
            .as_primitive::<arrow_array::types::Float64Type>()
            .values()
            .to_vec();
        let i = row.min(vals.len() - 1);
        vals[i] = v;
        Arc::new(Float64Array::from(vals)) as ArrayRef
    }
}

pub(super) fn all_i64(v: i64) -> impl Fn(&ArrayRef) -> ArrayRef {
    move |a: &ArrayRef| Arc::new(Int64Array::from(vec![v; a.len()])) as ArrayRef
}
