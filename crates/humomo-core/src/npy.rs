//! A safe reader of NumPy `.npy` arrays (format versions 1.0, 2.0 and 3.0).
//!
//! Nothing read from the file is trusted before it is checked: the magic
//! string, the version, the header length (against the bytes present), the
//! header dictionary (exactly the keys `descr`, `fortran_order` and `shape`,
//! as Python literals), the dtype (little- or big-endian `f4`, `f8`, `i1` to
//! `i8`, `u1` to `u8`, `b1`), and that `prod(shape) * itemsize` equals the
//! payload length exactly. Only then is the output allocated, through
//! [`crate::memory::try_vec`]. Errors are [`Error::Parse`] with `line: 0`
//! naming the file (and, for npz members, the entry).
//!
//! Values are returned as `f64` in C (row-major) order; Fortran-ordered arrays
//! are reordered. Integers wider than 53 bits may round. NaN and infinite
//! float values are returned as stored (they are data, not a parse error);
//! the kernels reject them when a [`crate::Seq`] is built.

use std::io::Read;
use std::path::Path;

use crate::error::{Error, Result};
use crate::memory;

/// Arrays with more dimensions are refused (NumPy's own limit is 64).
pub const MAX_DIMS: usize = 64;

/// The element types this reader decodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Float,
    Int,
    Uint,
    Bool,
}

/// A checked dtype: kind, bytes per element, byte order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dtype {
    pub kind: Kind,
    pub size: usize,
    pub big_endian: bool,
}

impl Dtype {
    /// Parse a NumPy type string such as `<f4`, `>f8`, `|u1`, `<i8`, `|b1`.
    fn parse(descr: &str) -> Option<Dtype> {
        let b = descr.as_bytes();
        if b.len() < 3 {
            return None;
        }
        let big_endian = match b[0] {
            b'<' | b'=' => false,
            b'>' => true,
            b'|' => false,
            _ => return None,
        };
        let kind = match b[1] {
            b'f' => Kind::Float,
            b'i' => Kind::Int,
            b'u' => Kind::Uint,
            b'b' => Kind::Bool,
            _ => return None,
        };
        let size: usize = std::str::from_utf8(&b[2..]).ok()?.parse().ok()?;
        let ok = match kind {
            Kind::Float => size == 4 || size == 8,
            Kind::Int | Kind::Uint => matches!(size, 1 | 2 | 4 | 8),
            Kind::Bool => size == 1,
        };
        // `|` (not applicable) only for one-byte types; `=` is native order
        // (little-endian on every platform this runs on).
        if !ok || (b[0] == b'|' && size != 1) {
            return None;
        }
        Some(Dtype { kind, size, big_endian })
    }

    fn decode(&self, c: &[u8]) -> f64 {
        let mut a = [0u8; 8];
        a[..self.size].copy_from_slice(c);
        if self.big_endian {
            a[..self.size].reverse();
        }
        match (self.kind, self.size) {
            (Kind::Float, 4) => f32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            (Kind::Float, _) => f64::from_le_bytes(a),
            (Kind::Int, 1) => a[0] as i8 as f64,
            (Kind::Int, 2) => i16::from_le_bytes([a[0], a[1]]) as f64,
            (Kind::Int, 4) => i32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            (Kind::Int, _) => i64::from_le_bytes(a) as f64,
            (Kind::Uint, _) | (Kind::Bool, _) => u64::from_le_bytes(a) as f64,
        }
    }
}

/// A checked `.npy` header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Header {
    pub version: (u8, u8),
    pub dtype: Dtype,
    pub fortran_order: bool,
    pub shape: Vec<usize>,
    /// Byte offset of the payload.
    pub data_offset: usize,
    /// `prod(shape)`.
    pub count: usize,
}

fn err(file: &str, msg: impl Into<String>) -> Error {
    Error::Parse { file: file.to_string(), line: 0, msg: msg.into() }
}

/// The values of the header dictionary.
enum Value {
    Str(String),
    Bool(bool),
    Tuple(Vec<usize>),
}

/// A minimal parser of the Python literal dictionary NumPy writes, e.g.
/// `{'descr': '<f4', 'fortran_order': False, 'shape': (12, 99), }`.
struct DictParser<'a> {
    s: &'a [u8],
    i: usize,
}

impl DictParser<'_> {
    fn ws(&mut self) {
        while self.i < self.s.len() && self.s[self.i].is_ascii_whitespace() {
            self.i += 1;
        }
    }
    fn peek(&mut self) -> Option<u8> {
        self.ws();
        self.s.get(self.i).copied()
    }
    fn eat(&mut self, c: u8) -> bool {
        if self.peek() == Some(c) {
            self.i += 1;
            true
        } else {
            false
        }
    }
    fn string(&mut self) -> std::result::Result<String, String> {
        let q = self.peek().ok_or("unexpected end of header")?;
        if q != b'\'' && q != b'"' {
            return Err(format!("expected a quoted string at byte {}", self.i));
        }
        self.i += 1;
        let start = self.i;
        while self.i < self.s.len() && self.s[self.i] != q {
            if self.s[self.i] == b'\\' {
                return Err("escapes are not supported in header strings".into());
            }
            self.i += 1;
        }
        if self.i >= self.s.len() {
            return Err("unterminated string in header".into());
        }
        let out = std::str::from_utf8(&self.s[start..self.i]).map_err(|_| "header string is not UTF-8")?.to_string();
        self.i += 1;
        Ok(out)
    }
    fn word(&mut self, w: &[u8]) -> bool {
        self.ws();
        if self.s[self.i..].starts_with(w) {
            let after = self.s.get(self.i + w.len()).copied();
            if !after.is_some_and(|c| c.is_ascii_alphanumeric() || c == b'_') {
                self.i += w.len();
                return true;
            }
        }
        false
    }
    fn tuple(&mut self) -> std::result::Result<Vec<usize>, String> {
        if !self.eat(b'(') {
            return Err("shape: expected a tuple".into());
        }
        let mut dims = Vec::new();
        let mut trailing_comma = false;
        loop {
            if self.eat(b')') {
                break;
            }
            self.ws();
            let start = self.i;
            while self.i < self.s.len() && self.s[self.i].is_ascii_digit() {
                self.i += 1;
            }
            let digits = std::str::from_utf8(&self.s[start..self.i]).unwrap_or("");
            // Python 2 era writers put an `L` after long integers.
            if self.s.get(self.i) == Some(&b'L') {
                self.i += 1;
            }
            let d: usize = digits.parse().map_err(|_| {
                if digits.is_empty() {
                    format!("shape: expected a non-negative integer at byte {start}")
                } else {
                    format!("shape: dimension {digits} is too large")
                }
            })?;
            if dims.len() == MAX_DIMS {
                return Err(format!("shape: more than {MAX_DIMS} dimensions"));
            }
            dims.push(d);
            trailing_comma = self.eat(b',');
            if !trailing_comma {
                if self.eat(b')') {
                    break;
                }
                return Err("shape: expected ',' or ')'".into());
            }
        }
        // `(5)` is an int in Python, not a tuple.
        if dims.len() == 1 && !trailing_comma {
            return Err("shape: a one-element shape must be written (n,)".into());
        }
        Ok(dims)
    }
    fn value(&mut self) -> std::result::Result<Value, String> {
        match self.peek() {
            Some(b'\'') | Some(b'"') => Ok(Value::Str(self.string()?)),
            Some(b'(') => Ok(Value::Tuple(self.tuple()?)),
            Some(_) if self.word(b"True") => Ok(Value::Bool(true)),
            Some(_) if self.word(b"False") => Ok(Value::Bool(false)),
            Some(_) => Err(format!("unsupported value at byte {} of the header", self.i)),
            None => Err("unexpected end of header".into()),
        }
    }
}

fn parse_dict(text: &[u8]) -> std::result::Result<(String, bool, Vec<usize>), String> {
    let mut p = DictParser { s: text, i: 0 };
    if !p.eat(b'{') {
        return Err("header is not a dictionary".into());
    }
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    loop {
        if p.eat(b'}') {
            break;
        }
        let key = p.string()?;
        if !p.eat(b':') {
            return Err(format!("expected ':' after {key:?}"));
        }
        let v = p.value()?;
        let dup = match (key.as_str(), v) {
            ("descr", Value::Str(s)) => descr.replace(s).is_some(),
            ("fortran_order", Value::Bool(b)) => fortran.replace(b).is_some(),
            ("shape", Value::Tuple(t)) => shape.replace(t).is_some(),
            ("descr", _) => return Err("descr: expected a type string such as '<f4' (structured dtypes are not supported)".into()),
            ("fortran_order", _) => return Err("fortran_order: expected True or False".into()),
            ("shape", _) => return Err("shape: expected a tuple".into()),
            (k, _) => return Err(format!("unexpected key {k:?} in header")),
        };
        if dup {
            return Err(format!("key {key:?} given twice"));
        }
        if p.eat(b'}') {
            break;
        }
        if !p.eat(b',') {
            return Err("expected ',' or '}' in header".into());
        }
    }
    if p.peek().is_some() {
        return Err("trailing characters after the header dictionary".into());
    }
    match (descr, fortran, shape) {
        (Some(d), Some(f), Some(s)) => Ok((d, f, s)),
        _ => Err("header lacks one of 'descr', 'fortran_order', 'shape'".into()),
    }
}

/// Check the header of `.npy` bytes against the bytes present. `file` names
/// the source in errors (`"a.npz: S1/walking_1"` for an npz member).
pub fn parse_header(bytes: &[u8], file: &str) -> Result<Header> {
    if bytes.len() < 8 || &bytes[..6] != b"\x93NUMPY" {
        return Err(err(file, "not an .npy array (no \\x93NUMPY magic)"));
    }
    let version = (bytes[6], bytes[7]);
    let (hlen, start) = match version {
        (1, 0) if bytes.len() >= 10 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10usize),
        (2, 0) | (3, 0) if bytes.len() >= 12 => (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12),
        (1, 0) | (2, 0) | (3, 0) => return Err(err(file, "truncated .npy header")),
        (a, b) => return Err(err(file, format!("unsupported .npy format version {a}.{b}"))),
    };
    let end = start.checked_add(hlen).filter(|&e| e <= bytes.len()).ok_or_else(|| {
        err(file, format!("header length {hlen} runs past the end of the data ({} bytes)", bytes.len()))
    })?;
    let text = &bytes[start..end];
    if version.0 < 3 && !text.is_ascii() {
        return Err(err(file, "header of a version 1/2 .npy file is not ASCII"));
    }
    let (descr, fortran_order, shape) = parse_dict(text).map_err(|m| err(file, format!("bad .npy header: {m}")))?;
    let dtype = Dtype::parse(&descr)
        .ok_or_else(|| err(file, format!("unsupported dtype {descr:?} (float32/64, int, uint or bool expected)")))?;
    let count = shape
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .ok_or_else(|| err(file, format!("shape {shape:?} has more elements than can be addressed")))?;
    let payload = bytes.len() - end;
    let need = count.checked_mul(dtype.size);
    if need != Some(payload) {
        return Err(err(
            file,
            format!(
                "header shape {shape:?} of {descr} needs {} bytes of data but {payload} follow the header",
                need.map_or_else(|| "more than 2^64".to_string(), |n| n.to_string())
            ),
        ));
    }
    Ok(Header { version, dtype, fortran_order, shape, data_offset: end, count })
}

/// Decode `.npy` bytes into `(values, shape)`, values in C order.
pub fn from_bytes(bytes: &[u8], file: &str) -> Result<(Vec<f64>, Vec<usize>)> {
    let h = parse_header(bytes, file)?;
    let data = &bytes[h.data_offset..];
    let mut out = memory::try_vec::<f64>(h.count, &format!("{file}: {:?} array", h.shape))?;
    // (With no elements there is nothing to reorder, and Fortran strides of the
    // other dimensions could overflow: (0, 2^40, 2^40, 2^40).)
    if !h.fortran_order || h.shape.len() < 2 || h.count == 0 {
        out.extend(data.chunks_exact(h.dtype.size).map(|c| h.dtype.decode(c)));
    } else {
        // C-order position -> Fortran-order element: walk the C multi-index.
        let nd = h.shape.len();
        let mut strides = vec![1usize; nd]; // Fortran strides, in elements
        for k in 1..nd {
            strides[k] = strides[k - 1] * h.shape[k - 1];
        }
        let mut idx = vec![0usize; nd];
        let mut lin = 0usize;
        for _ in 0..h.count {
            let at = lin * h.dtype.size;
            out.push(h.dtype.decode(&data[at..at + h.dtype.size]));
            for k in (0..nd).rev() {
                idx[k] += 1;
                lin += strides[k];
                if idx[k] < h.shape[k] {
                    break;
                }
                lin -= strides[k] * idx[k];
                idx[k] = 0;
            }
        }
    }
    Ok((out, h.shape))
}

/// Read a `.npy` file into `(values, shape)`. The file's length is checked
/// against the memory budget before it is read, and its header against its
/// length before anything else is allocated.
pub fn read_npy(path: &Path) -> Result<(Vec<f64>, Vec<usize>)> {
    let shown = path.display().to_string();
    let bytes = read_file(path, &shown)?;
    from_bytes(&bytes, &shown)
}

/// Read a whole regular file, its length checked against the budget first.
pub(crate) fn read_file(path: &Path, shown: &str) -> Result<Vec<u8>> {
    let mut f = std::fs::File::open(path).map_err(|e| err(shown, format!("cannot open: {e}")))?;
    let meta = f.metadata().map_err(|e| err(shown, format!("cannot read: {e}")))?;
    if !meta.is_file() {
        return Err(err(shown, "not a regular file"));
    }
    let len = usize::try_from(meta.len()).map_err(|_| err(shown, "file too large to address"))?;
    let mut bytes = memory::try_vec::<u8>(len, &format!("{shown}: reading the file"))?;
    // A file that grows while it is read is cut at the length checked above.
    (&mut f).take(meta.len()).read_to_end(&mut bytes).map_err(|e| err(shown, format!("cannot read: {e}")))?;
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn npy(descr: &str, fortran: bool, shape: &str, data: &[u8]) -> Vec<u8> {
        let mut h = format!("{{'descr': '{descr}', 'fortran_order': {}, 'shape': {shape}, }}", if fortran { "True" } else { "False" });
        while (10 + h.len() + 1) % 64 != 0 {
            h.push(' ');
        }
        h.push('\n');
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend_from_slice(&(h.len() as u16).to_le_bytes());
        b.extend_from_slice(h.as_bytes());
        b.extend_from_slice(data);
        b
    }

    #[test]
    fn reads_float32_and_float64() {
        let data: Vec<u8> = [1.0f32, 2.5, -3.0, 4.0, 5.0, 6.0].iter().flat_map(|v| v.to_le_bytes()).collect();
        let (v, s) = from_bytes(&npy("<f4", false, "(2, 3)", &data), "a.npy").unwrap();
        assert_eq!((v, s), (vec![1.0, 2.5, -3.0, 4.0, 5.0, 6.0], vec![2, 3]));
        let data: Vec<u8> = [1.0f64, 2.0].iter().flat_map(|v| v.to_be_bytes()).collect();
        assert_eq!(from_bytes(&npy(">f8", false, "(2,)", &data), "b").unwrap(), (vec![1.0, 2.0], vec![2]));
        assert_eq!(from_bytes(&npy("<i8", false, "()", &(-7i64).to_le_bytes()), "c").unwrap(), (vec![-7.0], vec![]));
        assert_eq!(from_bytes(&npy("|u1", false, "(0, 5)", &[]), "d").unwrap(), (vec![], vec![0, 5]));
    }

    #[test]
    fn fortran_order_is_reordered() {
        // [[1, 2, 3], [4, 5, 6]] stored column by column.
        let data: Vec<u8> = [1i32, 4, 2, 5, 3, 6].iter().flat_map(|v| v.to_le_bytes()).collect();
        let (v, s) = from_bytes(&npy("<i4", true, "(2, 3)", &data), "f").unwrap();
        assert_eq!((v, s), (vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0], vec![2, 3]));
        // No elements, but dimensions whose Fortran strides overflow.
        let b = npy("<f8", true, "(0, 1099511627776, 1099511627776, 1099511627776)", &[]);
        assert_eq!(from_bytes(&b, "z").unwrap(), (vec![], vec![0, 1 << 40, 1 << 40, 1 << 40]));
    }

    #[test]
    fn shape_beyond_payload_is_an_error_before_allocating() {
        // 1e12 x 1e6 float64 claimed over 8 bytes of data.
        let b = npy("<f8", false, "(1000000000000, 1000000)", &[0; 8]);
        let e = from_bytes(&b, "huge.npy").unwrap_err();
        let m = e.to_string();
        assert!(matches!(e, Error::Parse { line: 0, .. }) && m.starts_with("huge.npy:0:") && m.contains("8 follow"), "{m}");
        // Overflowing products too.
        let e = from_bytes(&npy("<f8", false, "(18446744073709551615, 3)", &[0; 8]), "o.npy").unwrap_err();
        assert!(e.to_string().contains("more elements than can be addressed"), "{e}");
        // And a short payload.
        assert!(from_bytes(&npy("<f4", false, "(3,)", &[0; 8]), "s").is_err());
    }

    #[test]
    fn bad_headers_are_errors() {
        let d = [0u8; 4];
        for b in [
            b"\x93NUMPY".to_vec(),
            b"\x93NUMPY\x09\x00\x00\x00".to_vec(),
            b"\x93NUMPY\x01\x00\xff\xff{".to_vec(),
            npy("<f2", false, "(2,)", &d),
            npy("<c8", false, "(1,)", &[0; 8]),
            npy("|f4", false, "(1,)", &d),
            npy("<f4", false, "(1)", &d),
            npy("<f4", false, "(-1,)", &d),
            npy("<f4", false, "[1]", &d),
        ] {
            assert!(matches!(from_bytes(&b, "x.npy"), Err(Error::Parse { .. })), "{:?}", String::from_utf8_lossy(&b));
        }
        let mut b = npy("<f4", false, "(1,)", &d);
        let h = b"{'descr': '<f4', 'shape': (1,), }";
        b[10..10 + h.len()].copy_from_slice(h);
        assert!(from_bytes(&b, "x").is_err());
    }

    #[test]
    fn read_npy_names_the_file() {
        let e = read_npy(Path::new("/nonexistent/a.npy")).unwrap_err();
        assert!(e.to_string().starts_with("/nonexistent/a.npy:0: cannot open"), "{e}");
        assert!(read_npy(Path::new("/dev/null")).unwrap_err().to_string().contains("not a regular file"));
    }
}
