//! A small writer for NumPy `.npz` archives (a zip of `.npy` files, stored uncompressed), so that
//! `numpy.load("file.npz")` reads rollouts directly.

use std::io::{Seek, Write};

use crate::{Error, Result};

/// An element type NumPy understands.
pub trait NpyElement: Copy {
    /// NumPy dtype descriptor, e.g. "<f4".
    const DESCR: &'static str;
    /// Appends the little-endian bytes of `self`.
    fn put(self, out: &mut Vec<u8>);
}

impl NpyElement for f32 {
    const DESCR: &'static str = "<f4";
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}
impl NpyElement for f64 {
    const DESCR: &'static str = "<f8";
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}
impl NpyElement for u32 {
    const DESCR: &'static str = "<u4";
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}
impl NpyElement for u64 {
    const DESCR: &'static str = "<u8";
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}
impl NpyElement for u8 {
    const DESCR: &'static str = "|u1";
    fn put(self, out: &mut Vec<u8>) {
        out.push(self);
    }
}
impl NpyElement for bool {
    const DESCR: &'static str = "|b1";
    fn put(self, out: &mut Vec<u8>) {
        out.push(self as u8);
    }
}

fn npy_header(descr: &str, shape: &[usize]) -> Vec<u8> {
    let shape_txt = match shape {
        [one] => format!("({one},)"),
        dims => format!("({})", dims.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    };
    let mut dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_txt}, }}");
    // Magic (6) + version (2) + header length (2) + dict + '\n', padded to a multiple of 64.
    let unpadded = 10 + dict.len() + 1;
    dict.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    dict.push('\n');
    let mut h = b"\x93NUMPY\x01\x00".to_vec();
    h.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    h.extend_from_slice(dict.as_bytes());
    h
}

/// Writes arrays into an `.npz` archive.
pub struct NpzWriter<W: Write + Seek> {
    zip: zip::ZipWriter<W>,
}

impl<W: Write + Seek> NpzWriter<W> {
    /// Starts an archive on `out`.
    pub fn new(out: W) -> Self {
        NpzWriter { zip: zip::ZipWriter::new(out) }
    }

    fn entry(&mut self, name: &str, bytes: &[u8]) -> Result<()> {
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored)
            .large_file(bytes.len() > u32::MAX as usize / 2);
        let io = |e: std::io::Error| Error::Io { context: format!("writing {name}.npy"), source: e };
        self.zip.start_file(format!("{name}.npy"), options).map_err(|e| io(std::io::Error::other(e)))?;
        self.zip.write_all(bytes).map_err(io)
    }

    /// Adds array `name` of `shape` holding `data` (row-major).
    ///
    /// # Errors
    /// Shape/data mismatch, or an I/O failure.
    pub fn add<T: NpyElement>(&mut self, name: &str, shape: &[usize], data: &[T]) -> Result<()> {
        let count: usize = shape.iter().product();
        if count != data.len() {
            return Err(Error::InvalidArgument(format!(
                "array {name}: shape {shape:?} holds {count} values, got {}",
                data.len()
            )));
        }
        let mut bytes = npy_header(T::DESCR, shape);
        bytes.reserve(std::mem::size_of_val(data));
        for v in data {
            v.put(&mut bytes);
        }
        self.entry(name, &bytes)
    }

    /// Adds a 1-D array of strings (NumPy unicode, `<U{max len}`).
    ///
    /// # Errors
    /// An I/O failure.
    pub fn add_strings(&mut self, name: &str, items: &[String]) -> Result<()> {
        let width = items.iter().map(|s| s.chars().count()).max().unwrap_or(1).max(1);
        let mut bytes = npy_header(&format!("<U{width}"), &[items.len()]);
        for s in items {
            let mut n = 0;
            for c in s.chars() {
                bytes.extend_from_slice(&(c as u32).to_le_bytes());
                n += 1;
            }
            bytes.extend(std::iter::repeat_n(0u8, 4 * (width - n)));
        }
        self.entry(name, &bytes)
    }

    /// Finishes the archive.
    ///
    /// # Errors
    /// An I/O failure.
    pub fn finish(self) -> Result<W> {
        self.zip
            .finish()
            .map_err(|e| Error::Io { context: "finishing the .npz archive".into(), source: std::io::Error::other(e) })
    }
}
