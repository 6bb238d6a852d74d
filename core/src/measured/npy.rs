//! NumPy arrays: `.npy` files and `.npz` archives (a zip of `.npy`
//! entries, as `np.savez` and `np.savez_compressed` write them), read as
//! `f64` in C (row-major) order whatever their element type, byte order
//! or memory order.
//!
//! The `.npy` header and data are decoded by `ndarray-npy` (the `ndarray`
//! project's NumPy reader, on current `zip`, with the array length computed
//! with overflow checks); the `.npz` archive is opened with `zip` directly
//! (deflate only, no other codec). Chosen over `npyz` with its `npz`
//! feature, which pins the old `zip` 0.6 line with every default codec (C
//! builds of zstd and bzip2, AES) and multiplies a header's shape
//! unchecked, which panics on a hostile header in a debug build. Opening
//! the archive here, not through `ndarray-npy`'s `NpzReader`, lets every
//! array's size be checked before anything is allocated for it.
//!
//! Nothing is allocated from what a header claims: the header's length and
//! the data's byte count are held against the bytes actually present
//! before they are decoded, and an array may hold at most
//! [`MAX_ARRAY_ELEMENTS`] elements. A file cut short is a
//! [`MeasuredError::Truncated`], never a panic.

use super::error::MeasuredError;
use ndarray::ArrayD;
use ndarray_npy::ReadNpyExt;
use ndarray_npy::npy::header::Header;
use std::io::{Cursor, Read};
use std::path::{Path, PathBuf};

/// The most elements one array may hold: 64 Mi (512 MiB as `f64`); a
/// 640 x 480 ToF frame is 0.3 Mi.
pub const MAX_ARRAY_ELEMENTS: usize = 1 << 26;
/// The longest `.npy` header read, bytes (NumPy itself refuses headers
/// over 10 000 bytes by default).
pub const MAX_HEADER_BYTES: usize = 1 << 16;
/// The deepest nesting of brackets a header may have (NumPy's headers of
/// plain arrays nest 2 deep: the dict and the shape tuple).
const MAX_HEADER_NESTING: usize = 16;

const MAGIC: &[u8] = b"\x93NUMPY";

/// The element type of an array as stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Dtype {
    U8,
    U16,
    U32,
    U64,
    I8,
    I16,
    I32,
    I64,
    F32,
    F64,
}

impl Dtype {
    /// The element type of a NumPy descriptor (`<u2`, `>f8`, `|u1`), or
    /// `None` for any other (complex, bool, half float, strings, records,
    /// the native-order `=` prefix that NumPy does not write).
    pub fn from_descr(descr: &str) -> Option<Dtype> {
        let (order, code) = match descr.as_bytes().first() {
            Some(b'<' | b'>' | b'|') => (Some(descr.as_bytes()[0]), &descr[1..]),
            _ => (None, descr),
        };
        let dtype = match code {
            "u1" | "B" => Dtype::U8,
            "i1" | "b" => Dtype::I8,
            "u2" => Dtype::U16,
            "u4" => Dtype::U32,
            "u8" => Dtype::U64,
            "i2" => Dtype::I16,
            "i4" => Dtype::I32,
            "i8" => Dtype::I64,
            "f4" => Dtype::F32,
            "f8" => Dtype::F64,
            _ => return None,
        };
        // Multi-byte types need a byte order; single bytes take `|` or none.
        let ok = match order {
            Some(b'<' | b'>') => dtype.size() > 1,
            Some(_) => dtype.size() == 1,
            None => dtype.size() == 1 && code.len() == 2,
        };
        ok.then_some(dtype)
    }

    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            Dtype::U8 | Dtype::I8 => 1,
            Dtype::U16 | Dtype::I16 => 2,
            Dtype::U32 | Dtype::I32 | Dtype::F32 => 4,
            Dtype::U64 | Dtype::I64 | Dtype::F64 => 8,
        }
    }

    /// NumPy's name of the type (`uint16`, `float64`).
    pub fn name(self) -> &'static str {
        match self {
            Dtype::U8 => "uint8",
            Dtype::U16 => "uint16",
            Dtype::U32 => "uint32",
            Dtype::U64 => "uint64",
            Dtype::I8 => "int8",
            Dtype::I16 => "int16",
            Dtype::I32 => "int32",
            Dtype::I64 => "int64",
            Dtype::F32 => "float32",
            Dtype::F64 => "float64",
        }
    }
}

/// One array, its values as `f64` in C order.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    /// The shape as stored (`[rows, cols]`, `[frames, rows, cols]`).
    pub shape: Vec<usize>,
    /// The element type as stored.
    pub dtype: Dtype,
    /// The values, row-major (the last index fastest) whatever the file's
    /// order.
    pub data: Vec<f64>,
}

/// A shape as the errors write it: `385 x 640`, `(7,)` for one dimension,
/// `()` for a scalar.
pub fn fmt_shape(shape: &[usize]) -> String {
    match shape {
        [] => "()".to_string(),
        [n] => format!("({n},)"),
        _ => shape.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(" x "),
    }
}

/// Reads an `.npy` file.
pub fn read_npy(path: &Path) -> Result<NpyArray, MeasuredError> {
    let bytes = std::fs::read(path).map_err(|e| MeasuredError::io(path, e))?;
    parse_npy(&bytes, path, None)
}

/// Parses the bytes of an `.npy` file; `path` (and `array`, for an entry of
/// an `.npz`) name it in errors.
pub fn parse_npy(bytes: &[u8], path: &Path, array: Option<&str>) -> Result<NpyArray, MeasuredError> {
    let array_name = array.map(str::to_string);
    let npy_err = |message: String| MeasuredError::Npy { path: path.to_path_buf(), array: array_name.clone(), message };
    let truncated = |message: String| MeasuredError::Truncated { path: path.to_path_buf(), array: array_name.clone(), message };
    let data_start = header_end(bytes, &npy_err, &truncated)?;
    let header = Header::from_reader(&mut &bytes[..data_start]).map_err(|e| npy_err(format!("not a valid .npy header: {e}")))?;
    // The descriptor as a Python literal: `'<u2'` for a plain type (quotes
    // and all), a list of tuples for a record type.
    let literal = header.type_descriptor.to_string();
    let descr = literal
        .strip_prefix('\'')
        .and_then(|s| s.strip_suffix('\''))
        .or_else(|| literal.strip_prefix('"').and_then(|s| s.strip_suffix('"')))
        .unwrap_or(&literal)
        .to_string();
    let dtype = Dtype::from_descr(&descr).ok_or_else(|| MeasuredError::Dtype {
        path: path.to_path_buf(),
        array: array_name.clone(),
        dtype: descr.clone(),
    })?;
    let shape = header.shape.clone();
    let count = shape.iter().try_fold(1usize, |n, &d| n.checked_mul(d));
    let count = match count {
        Some(n) if n <= MAX_ARRAY_ELEMENTS => n,
        _ => {
            return Err(npy_err(format!(
                "the header describes a {} array of {}, more than the {MAX_ARRAY_ELEMENTS} elements an array may hold",
                dtype.name(),
                fmt_shape(&shape)
            )));
        }
    };
    let need = count * dtype.size();
    let have = bytes.len() - data_start;
    let described = || format!("the header describes {} {} ({need} bytes of data)", fmt_shape(&shape), dtype.name());
    if have < need {
        return Err(truncated(format!("{}, but only {have} bytes follow the header", described())));
    }
    if have > need {
        return Err(npy_err(format!("{}, but {have} bytes follow the header ({} too many)", described(), have - need)));
    }
    fn to_f64<T: ndarray_npy::ReadableElement + Copy + Into<f64>>(bytes: &[u8]) -> Result<Vec<f64>, ndarray_npy::ReadNpyError> {
        let a = ArrayD::<T>::read_npy(bytes)?;
        Ok(a.iter().map(|&v| v.into()).collect())
    }
    // 64-bit integers have no lossless `Into<f64>`; values beyond 2^53 are
    // rounded (no distance or tap count comes near).
    fn wide_to_f64<T: ndarray_npy::ReadableElement + Copy>(
        bytes: &[u8],
        conv: fn(T) -> f64,
    ) -> Result<Vec<f64>, ndarray_npy::ReadNpyError> {
        let a = ArrayD::<T>::read_npy(bytes)?;
        Ok(a.iter().map(|&v| conv(v)).collect())
    }
    let data = match dtype {
        Dtype::U8 => to_f64::<u8>(bytes),
        Dtype::U16 => to_f64::<u16>(bytes),
        Dtype::U32 => to_f64::<u32>(bytes),
        Dtype::U64 => wide_to_f64::<u64>(bytes, |v| v as f64),
        Dtype::I8 => to_f64::<i8>(bytes),
        Dtype::I16 => to_f64::<i16>(bytes),
        Dtype::I32 => to_f64::<i32>(bytes),
        Dtype::I64 => wide_to_f64::<i64>(bytes, |v| v as f64),
        Dtype::F32 => to_f64::<f32>(bytes),
        Dtype::F64 => to_f64::<f64>(bytes),
    }
    .map_err(|e| npy_err(format!("cannot decode the {} data: {e}", dtype.name())))?;
    Ok(NpyArray { shape, dtype, data })
}

/// Checks the fixed part of an `.npy` header (magic, version, header
/// length) against the bytes present and returns where the data begins.
fn header_end(
    bytes: &[u8],
    npy_err: &dyn Fn(String) -> MeasuredError,
    truncated: &dyn Fn(String) -> MeasuredError,
) -> Result<usize, MeasuredError> {
    let n = bytes.len();
    if n < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        if n < MAGIC.len() && MAGIC.starts_with(bytes) {
            return Err(truncated(format!("the file ends after {n} bytes, inside the .npy magic string")));
        }
        return Err(npy_err("not an .npy file (it does not begin with the magic string \\x93NUMPY)".to_string()));
    }
    let (len_at, len_bytes) = match bytes.get(6) {
        None => return Err(truncated(format!("the file ends after {n} bytes, before the .npy version"))),
        Some(1) => (8, 2),
        Some(2 | 3) => (8, 4),
        Some(&major) => {
            let minor = bytes.get(7).copied().unwrap_or(0);
            return Err(npy_err(format!("unknown .npy format version {major}.{minor} (valid: 1.0, 2.0, 3.0)")));
        }
    };
    let Some(len_field) = bytes.get(len_at..len_at + len_bytes) else {
        return Err(truncated(format!("the file ends after {n} bytes, inside the .npy header length")));
    };
    let header_len = len_field.iter().rev().fold(0usize, |acc, &b| (acc << 8) | b as usize);
    if header_len > MAX_HEADER_BYTES {
        return Err(npy_err(format!("the .npy header claims {header_len} bytes; at most {MAX_HEADER_BYTES} are read")));
    }
    let end = len_at + len_bytes + header_len;
    if end > n {
        return Err(truncated(format!("the .npy header claims {header_len} bytes, but the file ends after {n} bytes, inside it")));
    }
    let depth = bytes[len_at + len_bytes..end]
        .iter()
        .scan(0i64, |d, &b| {
            match b {
                b'(' | b'[' | b'{' => *d += 1,
                b')' | b']' | b'}' => *d -= 1,
                _ => {}
            }
            Some(*d)
        })
        .max()
        .unwrap_or(0);
    if depth > MAX_HEADER_NESTING as i64 {
        return Err(npy_err(format!(
            "the .npy header nests brackets {depth} deep; at most {MAX_HEADER_NESTING} (a plain array's nests 2)"
        )));
    }
    Ok(end)
}

/// An `.npz` archive held in memory, read array by array.
pub struct NpzArchive {
    path: PathBuf,
    zip: zip::ZipArchive<Cursor<Vec<u8>>>,
    /// Array name -> entry name (`dist` -> `dist.npy`), in archive order.
    entries: Vec<(String, String)>,
}

impl std::fmt::Debug for NpzArchive {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NpzArchive").field("path", &self.path).field("arrays", &self.names()).finish()
    }
}

impl NpzArchive {
    /// Opens an `.npz` file.
    pub fn open(path: &Path) -> Result<NpzArchive, MeasuredError> {
        let bytes = std::fs::read(path).map_err(|e| MeasuredError::io(path, e))?;
        NpzArchive::from_bytes(bytes, path)
    }

    /// Opens the bytes of an `.npz` file; `path` names it in errors.
    pub fn from_bytes(bytes: Vec<u8>, path: &Path) -> Result<NpzArchive, MeasuredError> {
        let len = bytes.len();
        let zip = zip::ZipArchive::new(Cursor::new(bytes)).map_err(|e| MeasuredError::Npz {
            path: path.to_path_buf(),
            message: format!("not a readable .npz archive ({len} bytes; cut short, or not a zip file): {e}"),
        })?;
        let mut entries = Vec::new();
        // NumPy's rule: an entry is an array if its name ends in `.npy` (an
        // entry whose name does not decode is no array).
        for name in zip.file_names().filter_map(|n| n.ok()) {
            if let Some(array) = name.strip_suffix(".npy") {
                entries.push((array.to_string(), name.to_string()));
            }
        }
        Ok(NpzArchive { path: path.to_path_buf(), zip, entries })
    }

    /// The archive's file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The names of its arrays (entry names less `.npy`), in archive order.
    pub fn names(&self) -> Vec<String> {
        self.entries.iter().map(|(a, _)| a.clone()).collect()
    }

    /// Reads array `name` (`dist`, or the entry name `dist.npy`).
    pub fn array(&mut self, name: &str) -> Result<NpyArray, MeasuredError> {
        let entry = self.entries.iter().find(|(a, e)| a == name || e == name).map(|(_, e)| e.clone());
        let Some(entry) = entry else {
            return Err(MeasuredError::MissingArray { path: self.path.clone(), array: name.to_string(), available: self.names() });
        };
        let npz_err = |e: &dyn std::fmt::Display| MeasuredError::Npz { path: self.path.clone(), message: format!("entry `{entry}`: {e}") };
        let limit = (MAX_ARRAY_ELEMENTS * 8 + MAX_HEADER_BYTES + 16) as u64;
        let mut file = self.zip.by_name(&entry).map_err(|e| npz_err(&e))?;
        if file.size() > limit {
            return Err(MeasuredError::Npy {
                path: self.path.clone(),
                array: Some(name.to_string()),
                message: format!("the entry holds {} bytes; an array may hold at most {limit}", file.size()),
            });
        }
        // The declared size is the archive's word: reserve no more than 16 MiB
        // on it, and let the read grow the buffer as data actually arrives.
        let mut bytes = Vec::with_capacity((file.size() as usize).min(1 << 24));
        (&mut file).take(limit + 1).read_to_end(&mut bytes).map_err(|e| npz_err(&e))?;
        if bytes.len() as u64 > limit {
            return Err(MeasuredError::Npy {
                path: self.path.clone(),
                array: Some(name.to_string()),
                message: format!("the entry decompresses to more than {limit} bytes, the most an array may hold"),
            });
        }
        drop(file);
        parse_npy(&bytes, &self.path, Some(name))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::io::Write;

    /// The bytes of a version 1.0 `.npy` file: `descr`, shape, C order
    /// (or Fortran), and the raw data bytes as given.
    pub(crate) fn npy_bytes(descr: &str, shape: &[usize], fortran: bool, data: &[u8]) -> Vec<u8> {
        let shape_txt = match shape {
            [n] => format!("({n},)"),
            _ => format!("({})", shape.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(", ")),
        };
        let fortran = if fortran { "True" } else { "False" };
        let mut dict = format!("{{'descr': '{descr}', 'fortran_order': {fortran}, 'shape': {shape_txt}, }}");
        while (10 + dict.len() + 1) % 64 != 0 {
            dict.push(' ');
        }
        dict.push('\n');
        let mut out = MAGIC.to_vec();
        out.extend([1u8, 0]);
        out.extend((dict.len() as u16).to_le_bytes());
        out.extend(dict.as_bytes());
        out.extend(data);
        out
    }

    pub(crate) fn f64_npy(shape: &[usize], values: &[f64]) -> Vec<u8> {
        npy_bytes("<f8", shape, false, &values.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>())
    }

    pub(crate) fn npz_bytes(entries: &[(&str, Vec<u8>)], deflate: bool) -> Vec<u8> {
        let mut w = zip::ZipWriter::new(Cursor::new(Vec::new()));
        let method = if deflate { zip::CompressionMethod::Deflated } else { zip::CompressionMethod::Stored };
        let opts = zip::write::SimpleFileOptions::default().compression_method(method);
        for (name, bytes) in entries {
            w.start_file(*name, opts).unwrap();
            w.write_all(bytes).unwrap();
        }
        w.finish().unwrap().into_inner()
    }

    fn p() -> &'static Path {
        Path::new("a.npy")
    }

    #[test]
    fn every_integer_and_float_type_reads_as_f64() {
        let vals: [f64; 6] = [0.0, 1.0, 2.0, 100.0, 127.0, 3.0];
        let cases: [(&str, Dtype, Vec<u8>); 10] = [
            ("|u1", Dtype::U8, vals.iter().map(|&v| v as u8).collect()),
            ("|i1", Dtype::I8, vals.iter().map(|&v| v as i8 as u8).collect()),
            ("<u2", Dtype::U16, vals.iter().flat_map(|&v| (v as u16).to_le_bytes()).collect()),
            (">u2", Dtype::U16, vals.iter().flat_map(|&v| (v as u16).to_be_bytes()).collect()),
            ("<i2", Dtype::I16, vals.iter().flat_map(|&v| (v as i16).to_le_bytes()).collect()),
            ("<u4", Dtype::U32, vals.iter().flat_map(|&v| (v as u32).to_le_bytes()).collect()),
            ("<i4", Dtype::I32, vals.iter().flat_map(|&v| (v as i32).to_le_bytes()).collect()),
            ("<i8", Dtype::I64, vals.iter().flat_map(|&v| (v as i64).to_le_bytes()).collect()),
            ("<f4", Dtype::F32, vals.iter().flat_map(|&v| (v as f32).to_le_bytes()).collect()),
            (">f8", Dtype::F64, vals.iter().flat_map(|&v| v.to_be_bytes()).collect()),
        ];
        for (descr, dtype, data) in cases {
            let a = parse_npy(&npy_bytes(descr, &[2, 3], false, &data), p(), None).unwrap_or_else(|e| panic!("{descr}: {e}"));
            assert_eq!((a.shape.as_slice(), a.dtype), (&[2usize, 3][..], dtype), "{descr}");
            assert_eq!(a.data, vals, "{descr}");
        }
        // Negative values of signed types.
        let a = parse_npy(&npy_bytes("<i2", &[2], false, &[0xff, 0xff, 0x00, 0x80]), p(), None).unwrap();
        assert_eq!(a.data, [-1.0, -32768.0]);
    }

    #[test]
    fn fortran_order_is_returned_in_c_order() {
        // [[1, 2, 3], [4, 5, 6]] stored column by column.
        let col_major: Vec<u8> = [1.0f64, 4.0, 2.0, 5.0, 3.0, 6.0].iter().flat_map(|v| v.to_le_bytes()).collect();
        let a = parse_npy(&npy_bytes("<f8", &[2, 3], true, &col_major), p(), None).unwrap();
        assert_eq!(a.data, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }

    #[test]
    fn truncated_files_are_errors_at_every_cut() {
        let full = f64_npy(&[4, 5], &(0..20).map(f64::from).collect::<Vec<_>>());
        for cut in 0..full.len() {
            let e = parse_npy(&full[..cut], p(), None).unwrap_err();
            let msg = e.to_string();
            assert!(msg.starts_with("a.npy: "), "{msg}");
            if cut == 0 || cut >= 6 {
                assert!(matches!(e, MeasuredError::Truncated { .. }), "cut {cut}: {e:?}");
            }
        }
        let half = parse_npy(&full[..full.len() / 2], p(), None).unwrap_err().to_string();
        assert!(half.contains("truncated: the header describes 4 x 5 float64 (160 bytes of data), but only"), "{half}");
        let e = parse_npy(&[full.clone(), vec![0; 3]].concat(), p(), None).unwrap_err().to_string();
        assert!(e.contains("(3 too many)"), "{e}");
    }

    #[test]
    fn hostile_headers_are_refused_before_allocating() {
        let e = parse_npy(&npy_bytes("<f8", &[1 << 40, 1 << 40], false, &[]), p(), None).unwrap_err().to_string();
        assert!(e.contains("more than the 67108864 elements"), "{e}");
        let e = parse_npy(&npy_bytes("<f8", &[1 << 12, 1 << 12], false, &[]), p(), None).unwrap_err();
        assert!(matches!(e, MeasuredError::Truncated { .. }), "{e:?}");
        // A version 2 header claiming 4 GiB of header.
        let mut b = MAGIC.to_vec();
        b.extend([2u8, 0, 0xff, 0xff, 0xff, 0xff]);
        let e = parse_npy(&b, p(), None).unwrap_err().to_string();
        assert!(e.contains("claims 4294967295 bytes"), "{e}");
        // Deep nesting.
        let deep = format!("{{'descr': {}'<f8'{}, 'fortran_order': False, 'shape': (1,), }}", "[".repeat(5000), "]".repeat(5000));
        let mut b = MAGIC.to_vec();
        b.extend([1u8, 0]);
        b.extend(((deep.len() + 1) as u16).to_le_bytes());
        b.extend(deep.as_bytes());
        b.push(b'\n');
        let e = parse_npy(&b, p(), None).unwrap_err().to_string();
        assert!(e.contains("nests brackets 5001 deep"), "{e}");
        let e = parse_npy(b"PK\x03\x04 not npy", p(), None).unwrap_err().to_string();
        assert_eq!(e, "a.npy: not an .npy file (it does not begin with the magic string \\x93NUMPY)");
        let mut b = npy_bytes("<f8", &[1], false, &[0; 8]);
        b[6] = 9;
        assert!(parse_npy(&b, p(), None).unwrap_err().to_string().contains("unknown .npy format version 9.0"));
    }

    #[test]
    fn unsupported_dtypes_name_the_descriptor_and_the_valid_ones() {
        for descr in ["<c16", "|b1", "<f2", "<U4", "=f8"] {
            let e = parse_npy(&npy_bytes(descr, &[1], false, &[0; 16]), Path::new("d.npz"), Some("amp")).unwrap_err();
            assert!(matches!(&e, MeasuredError::Dtype { dtype, .. } if dtype == descr), "{e:?}");
            let msg = e.to_string();
            assert!(msg.starts_with(&format!("d.npz: array `amp`: dtype `{descr}` is not read; valid: uint8")), "{msg}");
        }
        assert_eq!(Dtype::from_descr("u1"), Some(Dtype::U8));
        assert_eq!(Dtype::from_descr("<u1"), None);
        assert_eq!(Dtype::from_descr("|f8"), None);
    }

    #[test]
    fn npz_arrays_read_by_name_stored_or_deflated() {
        for deflate in [false, true] {
            let bytes = npz_bytes(
                &[("dist.npy", f64_npy(&[2, 2], &[1.0, 2.0, 3.0, 4.0])), ("amp.npy", npy_bytes("<u2", &[2], false, &[7, 0, 8, 0]))],
                deflate,
            );
            let mut z = NpzArchive::from_bytes(bytes.clone(), Path::new("x.npz")).unwrap();
            assert_eq!(z.names(), ["dist", "amp"]);
            assert_eq!(z.array("dist").unwrap().data, [1.0, 2.0, 3.0, 4.0]);
            assert_eq!(z.array("amp.npy").unwrap().data, [7.0, 8.0]);
            let e = z.array("phase0").unwrap_err();
            assert!(matches!(e, MeasuredError::MissingArray { .. }));
            assert_eq!(e.to_string(), "x.npz: no array `phase0` (the archive holds: dist, amp)");
            // Cut anywhere: an error naming the file, never a panic.
            for cut in (0..bytes.len()).step_by(7) {
                let r = NpzArchive::from_bytes(bytes[..cut].to_vec(), Path::new("x.npz")).and_then(|mut z| z.array("dist"));
                let e = r.unwrap_err().to_string();
                assert!(e.starts_with("x.npz: "), "{e}");
            }
        }
        let e = NpzArchive::from_bytes(b"not a zip".to_vec(), Path::new("x.npz")).unwrap_err().to_string();
        assert!(e.starts_with("x.npz: not a readable .npz archive (9 bytes; cut short, or not a zip file)"), "{e}");
    }

    #[test]
    fn shapes_are_written_as_people_read_them() {
        assert_eq!(fmt_shape(&[385, 640]), "385 x 640");
        assert_eq!(fmt_shape(&[7]), "(7,)");
        assert_eq!(fmt_shape(&[]), "()");
    }
}
