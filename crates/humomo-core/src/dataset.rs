//! Dataset inventories: which sequences a Human3.6M or CMU-Mocap release holds, which
//! are missing, and which training sequences are byte-identical copies of test data.
//! This is what `humomo data summary PATH` prints; the Python loaders
//! (`humomo.data`) report the same.
//!
//! Sources: the npz archives of the exp-map releases (`h36m_expmap_25fps.npz`, keys
//! `S<k>/<action>_<sub>`; `cmu_expmap.npz`, keys `<split>/<action>/<action>_<k>`) or
//! folders of the original text files (`S<k>/<action>_<sub>.txt`,
//! `<split>/<action>/<action>_<k>.txt`).

use std::collections::{BTreeMap, BTreeSet};
use std::io::Read;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Human3.6M subjects, test subject first in the copy check.
pub const H36M_SUBJECTS: [&str; 7] = ["S1", "S5", "S6", "S7", "S8", "S9", "S11"];
/// Human3.6M actions.
pub const H36M_ACTIONS: [&str; 15] = [
    "walking", "eating", "smoking", "discussion", "directions", "greeting", "phoning", "posing", "purchases", "sitting",
    "sittingdown", "takingphoto", "waiting", "walkingdog", "walkingtogether",
];
/// CMU-Mocap actions of the exp-map release.
pub const CMU_ACTIONS: [&str; 8] =
    ["basketball", "basketball_signal", "directing_traffic", "jumping", "running", "soccer", "walking", "washwindow"];

/// `(group, action, index)`: subject or split, action, subaction or take.
pub type Key = (String, String, usize);

/// What a release holds.
#[derive(Debug, Clone)]
pub struct Inventory {
    pub name: String,
    /// Frames of each present sequence.
    pub frames: BTreeMap<Key, usize>,
    /// Expected sequences that are absent.
    pub missing: Vec<Key>,
    /// Present non-test sequences that are byte-identical to a test sequence.
    pub duplicates: BTreeMap<Key, Key>,
    /// Column order of the table.
    pub groups: Vec<String>,
}

fn parse_err(file: &Path, msg: impl Into<String>) -> Error {
    Error::Parse { file: file.display().to_string(), line: 0, msg: msg.into() }
}

/// `(shape, data offset)` of an `.npy` payload, checked by [`crate::npy::parse_header`]
/// (magic, version, header dictionary, dtype, and that the shape matches the data
/// length exactly).
fn npy_shape(bytes: &[u8], file: &Path, key: &str) -> Result<(Vec<usize>, usize)> {
    let h = crate::npy::parse_header(bytes, &format!("{}: {key}", file.display())).map_err(|e| match e {
        // Keep the archive as the file and the member in the message.
        Error::Parse { msg, .. } => parse_err(file, format!("{key}: {msg}")),
        e => e,
    })?;
    Ok((h.shape, h.data_offset))
}

/// An npz entry: shape and raw (undecoded) data bytes.
pub type RawArray = (Vec<usize>, Vec<u8>);

/// The most an npz member may inflate: deflate cannot exceed about 1032:1, so a
/// member claiming more than this times its compressed size is corrupt.
const MAX_DEFLATE_RATIO: u64 = 1100;

/// The arrays of an npz archive: name (without `.npy`) -> (shape, data bytes).
pub fn read_npz_raw(path: &Path) -> Result<BTreeMap<String, RawArray>> {
    let f = std::fs::File::open(path).map_err(|e| parse_err(path, format!("cannot open: {e}")))?;
    let meta = f.metadata().map_err(|e| parse_err(path, format!("cannot read: {e}")))?;
    if !meta.is_file() {
        return Err(parse_err(path, "not a regular file"));
    }
    read_npz_from(std::io::BufReader::new(f), meta.len(), path)
}

/// [`read_npz_raw`] of an archive held in memory; `file` names it in errors.
pub fn read_npz_raw_bytes(bytes: &[u8], file: &Path) -> Result<BTreeMap<String, RawArray>> {
    read_npz_from(std::io::Cursor::new(bytes), bytes.len() as u64, file)
}

/// Read every member of a zip archive of `archive_len` bytes. A member's declared
/// size is checked against its compressed size (deflate ratio, or equality when
/// stored), the archive's length and the memory budget (all members together)
/// before any buffer is made, and no member may yield more bytes than it declares.
fn read_npz_from<R: std::io::Read + std::io::Seek>(r: R, archive_len: u64, path: &Path) -> Result<BTreeMap<String, RawArray>> {
    let mut z = zip::ZipArchive::new(r).map_err(|e| parse_err(path, format!("not an npz (zip) archive: {e}")))?;
    let mut out = BTreeMap::new();
    let mut total: u64 = 0;
    for i in 0..z.len() {
        let entry = z.by_index(i).map_err(|e| parse_err(path, format!("entry {i}: {e}")))?;
        let name = entry.name().map_err(|e| parse_err(path, format!("entry {i}: {e}")))?.trim_end_matches(".npy").to_string();
        let (size, packed) = (entry.size(), entry.compressed_size());
        if packed > archive_len {
            return Err(parse_err(path, format!("{name}: claims {packed} compressed bytes, more than the archive's {archive_len}")));
        }
        let stored = entry.compression() == zip::CompressionMethod::Stored;
        if (stored && size != packed) || size > packed.saturating_mul(MAX_DEFLATE_RATIO).saturating_add(1024) {
            return Err(parse_err(
                path,
                format!("{name}: claims {size} bytes uncompressed from {packed} compressed; the archive is corrupt"),
            ));
        }
        total = total.saturating_add(size);
        crate::memory::check(total, &format!("{}: {name} (all members so far, uncompressed)", path.display()))?;
        let cap = usize::try_from(size).map_err(|_| parse_err(path, format!("{name}: {size} bytes cannot be addressed")))?;
        let mut bytes = crate::memory::try_vec::<u8>(cap, &format!("{}: {name}", path.display()))?;
        // One byte past the declared size tells a member that inflates to more.
        entry.take(size.saturating_add(1)).read_to_end(&mut bytes).map_err(|e| parse_err(path, format!("{name}: {e}")))?;
        if bytes.len() as u64 != size {
            return Err(parse_err(path, format!("{name}: inflates to {} bytes but declares {size}", bytes.len())));
        }
        let (shape, start) = npy_shape(&bytes, path, &name)?;
        bytes.drain(..start);
        out.insert(name, (shape, bytes));
    }
    Ok(out)
}

fn parse_h36m(name: &str) -> Option<Key> {
    let (subject, rest) = name.split_once('/')?;
    let (action, sub) = rest.rsplit_once('_')?;
    Some((subject.to_string(), action.to_string(), sub.parse().ok()?))
}

fn parse_cmu(name: &str) -> Option<Key> {
    let mut it = name.split('/');
    let (split, action, stem) = (it.next()?, it.next()?, it.next()?);
    let (a2, k) = stem.rsplit_once('_')?;
    if a2 != action || !(split == "train" || split == "test") {
        return None;
    }
    Some((split.to_string(), action.to_string(), k.parse().ok()?))
}

/// Text files under `root` matching `pattern_depth` path components, as (key, path).
fn text_files(root: &Path, depth: usize) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![(root.to_path_buf(), 0usize)];
    while let Some((dir, d)) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&dir) else { continue };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() && d + 1 < depth {
                stack.push((p, d + 1));
            } else if p.is_file() && d + 1 == depth && p.extension().is_some_and(|x| x == "txt") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// Sequences as (key -> (frames, content digest bytes)).
type Content = BTreeMap<Key, (usize, Vec<u8>)>;

fn from_npz(path: &Path, parse: fn(&str) -> Option<Key>, cols: usize) -> Result<Content> {
    content_of_arrays(read_npz_raw(path)?, path, parse, cols)
}

fn content_of_arrays(arrays: BTreeMap<String, RawArray>, path: &Path, parse: fn(&str) -> Option<Key>, cols: usize) -> Result<Content> {
    let mut out = Content::new();
    for (name, (shape, data)) in arrays {
        let Some(key) = parse(&name) else { continue };
        if shape.len() != 2 || shape[1] != cols {
            return Err(parse_err(path, format!("{name}: expected (frames, {cols}) exp-map rows, got {shape:?}")));
        }
        out.insert(key, (shape[0], data));
    }
    Ok(out)
}

fn from_text(files: &[PathBuf], root: &Path, parse: fn(&str) -> Option<Key>, step: usize) -> Result<Content> {
    let mut out = Content::new();
    let mut total: u64 = 0;
    for f in files {
        let rel = f.strip_prefix(root).unwrap_or(f).with_extension("");
        let name = rel.components().map(|c| c.as_os_str().to_string_lossy().to_string()).collect::<Vec<_>>().join("/");
        let Some(key) = parse(&name) else { continue };
        // Every file's bytes are kept for the copy check: all of them must fit.
        let len = std::fs::metadata(f).map_err(|e| parse_err(f, format!("cannot read: {e}")))?.len();
        total = total.saturating_add(len);
        crate::memory::check(total, &format!("{}: text files up to {}", root.display(), f.display()))?;
        let bytes = crate::npy::read_file(f, &f.display().to_string())?;
        let rows = bytes.split(|&b| b == b'\n').filter(|l| l.iter().any(|c| !c.is_ascii_whitespace())).count();
        out.insert(key, (rows.div_ceil(step), bytes));
    }
    Ok(out)
}

fn finish(name: &str, content: Content, expected: Vec<Key>, test_group: &str, groups: Vec<String>) -> Inventory {
    let frames = content.iter().map(|(k, (n, _))| (k.clone(), *n)).collect();
    let missing = expected.into_iter().filter(|k| !content.contains_key(k)).collect();
    // Test data by content (the first key in order for equal bytes): one lookup per
    // sequence, not a scan of all test sequences (archives may hold many entries).
    let mut test_by_data: BTreeMap<&[u8], &Key> = BTreeMap::new();
    for (t, (_, d)) in content.iter().filter(|(t, _)| t.0 == test_group) {
        test_by_data.entry(d.as_slice()).or_insert(t);
    }
    let mut duplicates = BTreeMap::new();
    for (k, (_, data)) in &content {
        if k.0 == test_group {
            continue;
        }
        if let Some(tk) = test_by_data.get(data.as_slice()) {
            duplicates.insert(k.clone(), (*tk).clone());
        }
    }
    Inventory { name: name.to_string(), frames, missing, duplicates, groups }
}

/// How one release is laid out on disk.
struct Layout {
    npz: &'static str,
    parse: fn(&str) -> Option<Key>,
    /// Exp-map values per row.
    cols: usize,
    /// Path components of a text file below the root (`S1/walking_1.txt`: 2).
    depth: usize,
    /// Rows of a text file per frame of the npz (50 Hz text vs 25 fps npz: 2).
    text_step: usize,
    text_pattern: &'static str,
}

/// Sequences of a release at `root`: its npz (the file, or a folder holding it), else
/// its text files (in `root` or `root/raw`).
fn content(root: &Path, l: &Layout) -> Result<Content> {
    let npz = if root.extension().is_some_and(|e| e == "npz") { root.to_path_buf() } else { root.join(l.npz) };
    if npz.is_file() {
        return from_npz(&npz, l.parse, l.cols);
    }
    let base = if root.join("raw").is_dir() && text_files(root, l.depth).is_empty() { root.join("raw") } else { root.to_path_buf() };
    let files = text_files(&base, l.depth);
    if files.is_empty() {
        return Err(Error::param("path", format!("{}: no {} and no {} files", root.display(), l.npz, l.text_pattern)));
    }
    from_text(&files, &base, l.parse, l.text_step)
}

/// The Human3.6M release at `root` (the npz, a folder holding it, or a folder of text
/// files; text frames are counted at 25 fps, every second 50 Hz row).
pub fn h36m_inventory(root: &Path) -> Result<Inventory> {
    Ok(h36m_finish(content(root, &H36M_LAYOUT)?))
}

const H36M_LAYOUT: Layout = Layout {
    npz: "h36m_expmap_25fps.npz",
    parse: parse_h36m,
    cols: 99,
    depth: 2,
    text_step: 2,
    text_pattern: "S*/<action>_<sub>.txt",
};

const CMU_LAYOUT: Layout = Layout {
    npz: "cmu_expmap.npz",
    parse: parse_cmu,
    cols: 117,
    depth: 3,
    text_step: 1,
    text_pattern: "<split>/<action>/<action>_<k>.txt",
};

fn h36m_finish(content: Content) -> Inventory {
    let expected = H36M_SUBJECTS
        .iter()
        .flat_map(|s| H36M_ACTIONS.iter().flat_map(move |a| (1..=2).map(move |k| (s.to_string(), a.to_string(), k))))
        .collect();
    let groups = H36M_SUBJECTS.iter().map(|s| s.to_string()).collect();
    finish("Human3.6M", content, expected, "S5", groups)
}

fn cmu_finish(content: Content) -> Inventory {
    let expected = CMU_ACTIONS
        .iter()
        .flat_map(|a| {
            (1..=5).map(move |k| ("train".to_string(), a.to_string(), k)).chain(std::iter::once(("test".to_string(), a.to_string(), 1)))
        })
        .collect();
    finish("CMU-Mocap", content, expected, "test", vec!["test".into(), "train".into()])
}

/// The inventory of an npz release held in memory (`cmu`: CMU-Mocap keys and 117
/// columns, else Human3.6M's and 99); `file` names it in errors.
pub fn npz_inventory_from_bytes(bytes: &[u8], file: &Path, cmu: bool) -> Result<Inventory> {
    let l = if cmu { &CMU_LAYOUT } else { &H36M_LAYOUT };
    let c = content_of_arrays(read_npz_raw_bytes(bytes, file)?, file, l.parse, l.cols)?;
    Ok(if cmu { cmu_finish(c) } else { h36m_finish(c) })
}

/// The CMU-Mocap release at `root` (`cmu_expmap.npz`, a folder holding it, or text files).
pub fn cmu_inventory(root: &Path) -> Result<Inventory> {
    Ok(cmu_finish(content(root, &CMU_LAYOUT)?))
}

/// Whichever release `path` holds.
pub fn inventory(path: &Path) -> Result<Inventory> {
    if !path.exists() {
        return Err(Error::param("path", format!("{} does not exist", path.display())));
    }
    let is_cmu = path.file_name().is_some_and(|n| n.to_string_lossy().contains("cmu")) || path.join("cmu_expmap.npz").is_file();
    if is_cmu {
        cmu_inventory(path)
    } else {
        h36m_inventory(path)
    }
}

fn fmt(k: &Key) -> String {
    format!("{}/{}_{}", k.0, k.1, k.2)
}

impl Inventory {
    /// Integrity report: counts, missing and duplicate sequences.
    pub fn report(&self) -> String {
        let total: usize = self.frames.values().sum();
        let mut out = format!("{}: {} sequences, {} frames", self.name, self.frames.len(), total);
        if !self.missing.is_empty() {
            out += &format!(
                "\nMISSING ({}): {}",
                self.missing.len(),
                self.missing.iter().map(fmt).collect::<Vec<_>>().join(", ")
            );
        }
        if !self.duplicates.is_empty() {
            out += &format!(
                "\nDUPLICATES of test data ({}): {}",
                self.duplicates.len(),
                self.duplicates.iter().map(|(k, v)| format!("{} = {}", fmt(k), fmt(v))).collect::<Vec<_>>().join(", ")
            );
        }
        out
    }

    /// Groups x actions table of frame counts ('-' missing, '*' copy of test data).
    pub fn table(&self) -> String {
        let mut keys: BTreeSet<&Key> = self.frames.keys().collect();
        keys.extend(self.missing.iter());
        let actions: BTreeSet<&str> = keys.iter().map(|k| k.1.as_str()).collect();
        // Subactions of each (group, action), in one pass over the keys.
        let mut by_cell: BTreeMap<(&str, &str), BTreeSet<usize>> = BTreeMap::new();
        for k in &keys {
            by_cell.entry((k.0.as_str(), k.1.as_str())).or_default().insert(k.2);
        }
        let none = BTreeSet::new();
        let mut cells: BTreeMap<(&str, &str), String> = BTreeMap::new();
        for a in &actions {
            for g in &self.groups {
                let subs = by_cell.get(&(g.as_str(), *a)).unwrap_or(&none);
                let parts: Vec<String> = subs
                    .iter()
                    .map(|&s| {
                        let k = (g.clone(), a.to_string(), s);
                        match self.frames.get(&k) {
                            Some(n) => format!("{n}{}", if self.duplicates.contains_key(&k) { "*" } else { "" }),
                            None => "-".into(),
                        }
                    })
                    .collect();
                cells.insert((a, g.as_str()), parts.join("/"));
            }
        }
        let width = self.groups.iter().map(|g| g.len()).chain(cells.values().map(|c| c.len())).max().unwrap_or(4) + 2;
        let mut out = format!("{:<18}", "action");
        for g in &self.groups {
            out += &format!("{g:>width$}");
        }
        let rule = "-".repeat(out.len());
        out = format!("{out}\n{rule}");
        for a in &actions {
            out += &format!("\n{a:<18}");
            for g in &self.groups {
                out += &format!("{:>width$}", cells[&(*a, g.as_str())]);
            }
        }
        out += "\nframes per subaction (1/2/...); '-' missing here; '*' byte-identical copy of test data";
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_headers() {
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        let h = "{'descr': '<f4', 'fortran_order': False, 'shape': (12, 99), }";
        b.extend_from_slice(&(h.len() as u16).to_le_bytes());
        b.extend_from_slice(h.as_bytes());
        b.resize(b.len() + 12 * 99 * 4, 0);
        let (shape, start) = npy_shape(&b, Path::new("x.npz"), "k").unwrap();
        assert_eq!((shape, start), (vec![12, 99], 10 + h.len()));
        assert!(npy_shape(b"garbage!!!!!", Path::new("x.npz"), "k").is_err());
        // A header shape beyond the payload names the archive and the member.
        b.truncate(b.len() - 4);
        let e = npy_shape(&b, Path::new("x.npz"), "S1/walking_1").unwrap_err().to_string();
        assert!(e.starts_with("x.npz:0: S1/walking_1: header shape [12, 99]"), "{e}");
    }

    /// An npz (zip) archive of `.npy` members, deflated or stored.
    fn npz(members: &[(&str, Vec<u8>)], deflate: bool) -> Vec<u8> {
        use std::io::Write;
        let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
        let method = if deflate { zip::CompressionMethod::Deflated } else { zip::CompressionMethod::Stored };
        let opts = zip::write::SimpleFileOptions::default().compression_method(method);
        for (name, data) in members {
            w.start_file(format!("{name}.npy"), opts).unwrap();
            w.write_all(data).unwrap();
        }
        w.finish().unwrap().into_inner()
    }

    fn npy_f4(rows: usize, cols: usize) -> Vec<u8> {
        let mut h = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
        while (h.len() + 11) % 64 != 0 {
            h.push(' ');
        }
        h.push('\n');
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend_from_slice(&(h.len() as u16).to_le_bytes());
        b.extend_from_slice(h.as_bytes());
        b.extend((0..rows * cols).flat_map(|i| (i as f32).to_le_bytes()));
        b
    }

    /// Overwrite the uncompressed size of every member, in the local and the
    /// central headers.
    fn claim_size(z: &mut [u8], size: u32) {
        for i in 0..z.len().saturating_sub(4) {
            match &z[i..i + 4] {
                b"PK\x03\x04" => z[i + 22..i + 26].copy_from_slice(&size.to_le_bytes()),
                b"PK\x01\x02" => z[i + 24..i + 28].copy_from_slice(&size.to_le_bytes()),
                _ => {}
            }
        }
    }

    #[test]
    fn npz_from_bytes() {
        let z = npz(&[("S1/walking_1", npy_f4(3, 99)), ("S5/walking_1", npy_f4(3, 99)), ("S6/walking_2", npy_f4(3, 99))], true);
        let inv = npz_inventory_from_bytes(&z, Path::new("m.npz"), false).unwrap();
        assert_eq!(inv.frames.len(), 3);
        // Identical bytes: S1 and S6 copy the test subject's sequence.
        assert_eq!(inv.duplicates.len(), 2);
        assert!(inv.table().contains("walking"));
        let e = npz_inventory_from_bytes(&z, Path::new("m.npz"), true);
        assert!(e.unwrap().frames.is_empty(), "h36m keys are not CMU keys");
        let bad = npz(&[("S1/walking_1", npy_f4(3, 98))], false);
        assert!(npz_inventory_from_bytes(&bad, Path::new("m.npz"), false).unwrap_err().to_string().contains("expected (frames, 99)"));
    }

    #[test]
    fn npz_member_claiming_an_absurd_size_is_an_error() {
        for deflate in [true, false] {
            let mut z = npz(&[("S1/walking_1", npy_f4(2, 99))], deflate);
            claim_size(&mut z, 4_000_000_000);
            let e = read_npz_raw_bytes(&z, Path::new("bomb.npz")).unwrap_err();
            let m = e.to_string();
            assert!(m.starts_with("bomb.npz:0: S1/walking_1: claims 4000000000 bytes uncompressed"), "{m}");
        }
        // A member that claims fewer bytes than it inflates to.
        let mut z = npz(&[("S1/walking_1", npy_f4(20, 99))], true);
        claim_size(&mut z, 100);
        assert!(read_npz_raw_bytes(&z, Path::new("small.npz")).is_err());
        // Not an archive at all.
        assert!(read_npz_raw_bytes(b"PK\x05\x06 not a zip", Path::new("x.npz")).unwrap_err().to_string().starts_with("x.npz:0:"));
    }

    #[test]
    fn keys() {
        assert_eq!(parse_h36m("S11/sittingdown_2"), Some(("S11".into(), "sittingdown".into(), 2)));
        assert_eq!(parse_cmu("test/basketball_signal/basketball_signal_1"), Some(("test".into(), "basketball_signal".into(), 1)));
        assert_eq!(parse_cmu("test/walking/running_1"), None);
    }

    #[test]
    fn real_releases() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
        if !root.join("h36m").is_dir() {
            return;
        }
        let h = inventory(&root.join("h36m")).unwrap();
        assert_eq!((h.frames.len(), h.missing.len(), h.duplicates.len()), (189, 21, 5));
        assert_eq!(h.frames.values().sum::<usize>(), 215_011);
        assert_eq!(h.duplicates[&("S6".to_string(), "posing".to_string(), 1)], ("S5".to_string(), "posing".to_string(), 1));
        // The text sample (a few 50 Hz files) counts the same 25 fps frames as the npz.
        let t = inventory(&root.join("h36m").join("raw")).unwrap();
        assert!(!t.frames.is_empty());
        for (k, n) in &t.frames {
            assert_eq!(h.frames[k], *n, "{k:?}");
        }
        let c = inventory(&root.join("cmu")).unwrap();
        assert_eq!((c.frames.len(), c.missing.len()), (38, 10));
        assert!(c.table().contains("washwindow"));
    }
}
