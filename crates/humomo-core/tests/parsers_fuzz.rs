//! A short seeded run of generated and mutated inputs through every file parser
//! (issue 9: no input may crash, abort or hang; bad files give a clear error).
//! The long coverage-guided runs are in `fuzz/` (see fuzz/README.md).
//!
//! Each parser gets (a) well-formed inputs generated from random parameters,
//! checked against what was generated, and (b) those inputs, and the seed
//! corpus of `fuzz/seeds/`, mutated byte by byte: the parser must return
//! `Ok` with consistent sizes or an `Error::Parse` / `Error::Memory` naming the
//! file. Set `PROPTEST_CASES` to run more cases.

use std::io::Write;
use std::path::{Path, PathBuf};

use humomo_core::bvh::{parse_bvh, Channel};
use humomo_core::{dataset, npy, Error};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

fn config(cases: u32) -> Config {
    let cases = std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(cases);
    Config { cases, rng_seed: RngSeed::Fixed(9), failure_persistence: None, ..Config::default() }
}

/// The committed seed corpus of one fuzz target (read once per test binary).
fn seeds(target: &str) -> &'static [Vec<u8>] {
    static CACHE: std::sync::OnceLock<std::collections::BTreeMap<&'static str, Vec<Vec<u8>>>> = std::sync::OnceLock::new();
    let all = CACHE.get_or_init(|| {
        ["bvh", "npy", "npz"]
            .into_iter()
            .map(|t| {
                let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/seeds").join(t);
                let mut files: Vec<PathBuf> =
                    std::fs::read_dir(&dir).map(|d| d.flatten().map(|e| e.path()).collect()).unwrap_or_default();
                files.sort();
                (t, files.iter().filter_map(|f| std::fs::read(f).ok()).collect())
            })
            .collect()
    });
    all.get(target).map_or(&[], |v| v.as_slice())
}

/// One byte-level edit, as a coverage fuzzer makes them.
#[derive(Debug, Clone)]
enum Edit {
    Flip(usize, u8),
    Delete(usize, usize),
    Insert(usize, Vec<u8>),
    Duplicate(usize, usize),
    Truncate(usize),
    /// Overwrite 1, 2, 4 or 8 bytes with an "interesting" integer.
    Int(usize, u64, u8),
}

fn edit() -> impl Strategy<Value = Edit> {
    let tokens: Vec<&'static [u8]> = vec![
        b"\n", b"\r\n", b" ", b"{", b"}", b"ROOT a", b"JOINT b", b"End Site", b"OFFSET 0 0 0", b"CHANNELS 1 Xrotation",
        b"MOTION", b"Frames: 1000000000", b"Frame Time: 0", b"1e308", b"-1e308", b"nan", b"18446744073709551615", b"0",
        b"'shape': (", b"4294967295", b"),", b"'descr': '<f8'", b"True", b"PK\x03\x04", b"PK\x01\x02", b"\xff\xff\xff\xff",
    ];
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Flip(i, b)),
        (any::<usize>(), 1usize..16).prop_map(|(i, n)| Edit::Delete(i, n)),
        (any::<usize>(), proptest::sample::select(tokens)).prop_map(|(i, t)| Edit::Insert(i, t.to_vec())),
        (any::<usize>(), proptest::collection::vec(any::<u8>(), 1..8)).prop_map(|(i, t)| Edit::Insert(i, t)),
        (any::<usize>(), 1usize..64).prop_map(|(i, n)| Edit::Duplicate(i, n)),
        any::<usize>().prop_map(Edit::Truncate),
        (any::<usize>(), proptest::sample::select(vec![0u64, 1, 0x7f, 0xff, 0xffff, 0xffff_ffff, u64::MAX, 1 << 40]), 0u8..4)
            .prop_map(|(i, v, w)| Edit::Int(i, v, w)),
    ]
}

fn apply(data: &mut Vec<u8>, e: &Edit) {
    let n = data.len();
    match e {
        Edit::Flip(i, b) if n > 0 => data[i % n] ^= b | 1,
        Edit::Delete(i, k) if n > 0 => {
            let s = i % n;
            data.drain(s..(s + k).min(n));
        }
        Edit::Insert(i, t) => {
            let s = if n == 0 { 0 } else { i % (n + 1) };
            data.splice(s..s, t.iter().copied());
        }
        Edit::Duplicate(i, k) if n > 0 => {
            let s = i % n;
            let piece = data[s..(s + k).min(n)].to_vec();
            data.splice(s..s, piece);
        }
        Edit::Truncate(i) => data.truncate(if n == 0 { 0 } else { i % n }),
        Edit::Int(i, v, w) if n > 0 => {
            let width = 1usize << w;
            let s = i % n;
            let end = (s + width).min(n);
            data[s..end].copy_from_slice(&v.to_le_bytes()[..end - s]);
        }
        _ => {}
    }
}

fn mutate(mut data: Vec<u8>, edits: &[Edit]) -> Vec<u8> {
    for e in edits {
        apply(&mut data, e);
    }
    data
}

// ------------------------------------------------------------------ BVH

/// A generated BVH: text and what it should parse to.
#[derive(Debug, Clone)]
struct GenBvh {
    text: String,
    joints: usize,
    channels: usize,
    frames: usize,
}

const CHANNEL_NAMES: [&str; 6] = ["Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"];

fn gen_bvh() -> impl Strategy<Value = GenBvh> {
    let value = prop_oneof![-1000.0f64..1000.0, Just(0.0), Just(1e200), Just(-1e-300)];
    (
        // Parent of joint k + 1 among 0..=k (a random tree), channels of each joint.
        proptest::collection::vec((any::<usize>(), proptest::sample::subsequence((0..6).collect::<Vec<usize>>(), 0..=6)), 1..6),
        0usize..5,
        any::<bool>(),
        any::<bool>(),
        proptest::collection::vec(value, 64),
    )
        .prop_map(|(spec, frames, crlf, end_sites, vals)| {
            let nj = spec.len();
            let parent: Vec<Option<usize>> = (0..nj).map(|k| if k == 0 { None } else { Some(spec[k].0 % k) }).collect();
            let mut lines = vec!["HIERARCHY".to_string()];
            let mut vi = 0usize;
            let mut next_val = || {
                vi += 1;
                vals[vi % vals.len()]
            };
            // Depth-first emission of the tree.
            fn emit(
                j: usize,
                depth: usize,
                parent: &[Option<usize>],
                spec: &[(usize, Vec<usize>)],
                end_sites: bool,
                lines: &mut Vec<String>,
                next_val: &mut dyn FnMut() -> f64,
            ) {
                let ind = "  ".repeat(depth);
                lines.push(format!("{ind}{} j{j}", if j == 0 { "ROOT" } else { "JOINT" }));
                lines.push(format!("{ind}{{"));
                lines.push(format!("{ind}  OFFSET {} {} {}", next_val(), next_val(), next_val()));
                let ch = &spec[j].1;
                if !ch.is_empty() || j.is_multiple_of(2) {
                    let names: Vec<&str> = ch.iter().map(|&c| CHANNEL_NAMES[c]).collect();
                    lines.push(format!("{ind}  CHANNELS {} {}", ch.len(), names.join(" ")).trim_end().to_string());
                }
                let kids: Vec<usize> = (0..parent.len()).filter(|&k| parent[k] == Some(j)).collect();
                if kids.is_empty() && end_sites {
                    lines.push(format!("{ind}  End Site"));
                    lines.push(format!("{ind}  {{"));
                    lines.push(format!("{ind}    OFFSET 0 {} 0", next_val()));
                    lines.push(format!("{ind}  }}"));
                }
                for k in kids {
                    emit(k, depth + 1, parent, spec, end_sites, lines, next_val);
                }
                lines.push(format!("{ind}}}"));
            }
            emit(0, 0, &parent, &spec, end_sites, &mut lines, &mut next_val);
            let nchan: usize = spec.iter().map(|s| s.1.len()).sum();
            lines.push("MOTION".into());
            lines.push(format!("Frames: {}", if nchan == 0 { 0 } else { frames }));
            lines.push("Frame Time: 0.0083333".into());
            let frames = if nchan == 0 { 0 } else { frames };
            for _ in 0..frames {
                lines.push((0..nchan).map(|_| format!("{}", next_val())).collect::<Vec<_>>().join(" "));
            }
            let eol = if crlf { "\r\n" } else { "\n" };
            GenBvh { text: lines.join(eol) + eol, joints: nj, channels: nchan, frames }
        })
}

/// Any input: parse, and on success run forward kinematics.
fn check_bvh(data: &[u8]) -> Result<(), TestCaseError> {
    let Ok(text) = std::str::from_utf8(data) else { return Ok(()) };
    match parse_bvh(text, "p.bvh") {
        Ok(b) => {
            prop_assert_eq!(b.motion.len(), b.frames * b.channels());
            let p = b.try_positions().map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert!(p.iter().all(|v| v.is_finite()), "non-finite positions");
        }
        Err(Error::Parse { file, line, .. }) => {
            prop_assert_eq!(file.as_str(), "p.bvh");
            prop_assert!(line >= 1 && line <= text.lines().count() + 1, "line {} outside the file", line);
        }
        Err(Error::Memory { .. }) => {}
        Err(e) => return Err(TestCaseError::fail(format!("unexpected error {e:?}"))),
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(3000))]

    #[test]
    fn bvh_generated_parse_as_generated(g in gen_bvh()) {
        let b = parse_bvh(&g.text, "g.bvh").map_err(|e| TestCaseError::fail(format!("{e}\n{}", g.text)))?;
        prop_assert_eq!((b.joints.len(), b.channels(), b.frames), (g.joints, g.channels, g.frames));
        let pos = b.try_positions().unwrap();
        prop_assert!(pos.iter().all(|v| v.is_finite()));
        // The root's position channels move the root directly.
        let root = &b.joints[0];
        for f in 0..b.frames {
            let mut t = root.offset;
            for (k, c) in root.channels.iter().enumerate() {
                let v = b.motion[f * b.channels() + root.first_channel + k];
                match c { Channel::Xposition => t[0] += v, Channel::Yposition => t[1] += v, Channel::Zposition => t[2] += v, _ => {} }
            }
            let got = &pos[f * b.joints.len() * 3..f * b.joints.len() * 3 + 3];
            for k in 0..3 {
                prop_assert!((got[k] - t[k]).abs() <= 1e-9 * t[k].abs().max(1.0));
            }
        }
        // A wrong frame count in the header is an error, never an allocation.
        let claimed = g.text.replacen(&format!("Frames: {}", g.frames), &format!("Frames: {}", g.frames + 1_000_000_000), 1);
        prop_assert!(parse_bvh(&claimed, "g.bvh").is_err());
    }

    #[test]
    fn bvh_mutated_never_crash(g in gen_bvh(), edits in proptest::collection::vec(edit(), 1..6)) {
        check_bvh(&mutate(g.text.into_bytes(), &edits))?;
    }

    #[test]
    fn bvh_seeds_mutated_never_crash(pick in any::<usize>(), edits in proptest::collection::vec(edit(), 1..6)) {
        let s = seeds("bvh");
        prop_assume!(!s.is_empty());
        check_bvh(&mutate(s[pick % s.len()].clone(), &edits))?;
    }
}

// ------------------------------------------------------------------ .npy

#[derive(Debug, Clone)]
struct GenNpy {
    bytes: Vec<u8>,
    values: Vec<f64>,
    shape: Vec<usize>,
}

fn npy_bytes(descr: &str, fortran: bool, shape: &[usize], payload: &[u8], version: u8) -> Vec<u8> {
    let dims = match shape.len() {
        1 => format!("{},", shape[0]),
        _ => shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", "),
    };
    let mut h = format!("{{'descr': '{descr}', 'fortran_order': {}, 'shape': ({dims}), }}", if fortran { "True" } else { "False" });
    let pre = if version == 1 { 10 } else { 12 };
    while (pre + h.len() + 1) % 64 != 0 {
        h.push(' ');
    }
    h.push('\n');
    let mut b = b"\x93NUMPY".to_vec();
    b.extend_from_slice(&[version, 0]);
    if version == 1 {
        b.extend_from_slice(&(h.len() as u16).to_le_bytes());
    } else {
        b.extend_from_slice(&(h.len() as u32).to_le_bytes());
    }
    b.extend_from_slice(h.as_bytes());
    b.extend_from_slice(payload);
    b
}

fn gen_npy() -> impl Strategy<Value = GenNpy> {
    (
        proptest::sample::select(vec!["<f4", ">f4", "<f8", ">f8", "|i1", "<i2", ">i4", "<i8", "|u1", "<u2", "<u4", ">u8", "|b1"]),
        proptest::collection::vec(0usize..4, 0..4),
        any::<bool>(),
        proptest::sample::select(vec![1u8, 2, 3]),
        any::<u64>(),
    )
        .prop_map(|(descr, shape, fortran, version, seed)| {
            let count: usize = shape.iter().product();
            let size: usize = descr[2..].parse().unwrap();
            let big = descr.starts_with('>');
            let mut payload = Vec::new();
            let mut stored = Vec::new(); // values in file (storage) order
            let mut x = seed | 1;
            for _ in 0..count {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                let (v, mut raw): (f64, Vec<u8>) = match (&descr[1..2], size) {
                    ("f", 4) => { let v = (x % 2000) as f32 / 8.0 - 100.0; (v as f64, v.to_le_bytes().to_vec()) }
                    ("f", _) => { let v = (x % 2000) as f64 / 8.0 - 100.0; (v, v.to_le_bytes().to_vec()) }
                    ("i", 1) => { let v = x as i8; (v as f64, v.to_le_bytes().to_vec()) }
                    ("i", 2) => { let v = x as i16; (v as f64, v.to_le_bytes().to_vec()) }
                    ("i", 4) => { let v = x as i32; (v as f64, v.to_le_bytes().to_vec()) }
                    ("i", _) => { let v = (x as i64) >> 12; (v as f64, v.to_le_bytes().to_vec()) }
                    ("u", 1) => { let v = x as u8; (v as f64, vec![v]) }
                    ("u", 2) => { let v = x as u16; (v as f64, v.to_le_bytes().to_vec()) }
                    ("u", 4) => { let v = x as u32; (v as f64, v.to_le_bytes().to_vec()) }
                    ("u", _) => { let v = x >> 12; (v as f64, v.to_le_bytes().to_vec()) }
                    _ => { let v = (x & 1) as u8; (v as f64, vec![v]) }
                };
                if big {
                    raw.reverse();
                }
                payload.extend_from_slice(&raw);
                stored.push(v);
            }
            // C-order values: for Fortran storage, element (i0, i1, ...) sits at
            // sum(i_k * prod(shape[..k])).
            let values = if fortran && shape.len() > 1 {
                let mut out = Vec::with_capacity(count);
                let mut idx = vec![0usize; shape.len()];
                for _ in 0..count {
                    let mut lin = 0;
                    let mut stride = 1;
                    for (k, &i) in idx.iter().enumerate() {
                        lin += i * stride;
                        stride *= shape[k];
                    }
                    out.push(stored[lin]);
                    for k in (0..shape.len()).rev() {
                        idx[k] += 1;
                        if idx[k] < shape[k] { break; }
                        idx[k] = 0;
                    }
                }
                out
            } else {
                stored
            };
            GenNpy { bytes: npy_bytes(descr, fortran, &shape, &payload, version), values, shape }
        })
}

fn check_npy(data: &[u8]) -> Result<(), TestCaseError> {
    match npy::from_bytes(data, "p.npy") {
        Ok((v, shape)) => {
            prop_assert_eq!(v.len(), shape.iter().product::<usize>());
            let h = npy::parse_header(data, "p.npy").unwrap();
            prop_assert_eq!(data.len() - h.data_offset, v.len() * h.dtype.size);
        }
        Err(Error::Parse { file, line: 0, .. }) => prop_assert_eq!(file.as_str(), "p.npy"),
        Err(Error::Memory { .. }) => {}
        Err(e) => return Err(TestCaseError::fail(format!("unexpected error {e:?}"))),
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(3000))]

    #[test]
    fn npy_generated_round_trip(g in gen_npy()) {
        let (v, shape) = npy::from_bytes(&g.bytes, "g.npy").map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(&shape, &g.shape);
        prop_assert_eq!(&v, &g.values);
        // A payload one byte short or long is an error; so is a shape that claims more.
        let mut short = g.bytes.clone();
        short.push(0);
        prop_assert!(npy::from_bytes(&short, "g.npy").is_err());
        if !g.values.is_empty() {
            prop_assert!(npy::from_bytes(&g.bytes[..g.bytes.len() - 1], "g.npy").is_err());
        }
    }

    #[test]
    fn npy_mutated_never_crash(g in gen_npy(), edits in proptest::collection::vec(edit(), 1..6)) {
        check_npy(&mutate(g.bytes, &edits))?;
    }

    #[test]
    fn npy_seeds_mutated_never_crash(pick in any::<usize>(), edits in proptest::collection::vec(edit(), 1..6)) {
        let s = seeds("npy");
        prop_assume!(!s.is_empty());
        check_npy(&mutate(s[pick % s.len()].clone(), &edits))?;
    }
}

// ------------------------------------------------------------------ npz

fn zip_of(members: &[(String, Vec<u8>)], deflate: bool) -> Vec<u8> {
    let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let method = if deflate { zip::CompressionMethod::Deflated } else { zip::CompressionMethod::Stored };
    let opts = zip::write::SimpleFileOptions::default().compression_method(method);
    for (name, data) in members {
        w.start_file(format!("{name}.npy"), opts).unwrap();
        w.write_all(data).unwrap();
    }
    w.finish().unwrap().into_inner()
}

/// A generated Human3.6M-style npz: members `S<k>/<action>_<sub>` of (frames, 99) float32.
fn gen_npz() -> impl Strategy<Value = (Vec<u8>, usize)> {
    (
        proptest::collection::btree_map(
            (proptest::sample::select(vec!["S1", "S5", "S6", "S9"]), proptest::sample::select(vec!["walking", "eating"]), 1usize..3),
            (0usize..3, 0u8..3),
            1..5,
        ),
        any::<bool>(),
    )
        .prop_map(|(m, deflate)| {
            let members: Vec<(String, Vec<u8>)> = m
                .iter()
                .map(|((s, a, k), (frames, fill))| {
                    let payload: Vec<u8> = (0..frames * 99).flat_map(|i| ((i % 7) as f32 * *fill as f32).to_le_bytes()).collect();
                    (format!("{s}/{a}_{k}"), npy_bytes("<f4", false, &[*frames, 99], &payload, 1))
                })
                .collect();
            (zip_of(&members, deflate), members.len())
        })
}

fn check_npz(data: &[u8], cmu: bool) -> Result<(), TestCaseError> {
    match dataset::npz_inventory_from_bytes(data, Path::new("p.npz"), cmu) {
        Ok(inv) => {
            let _ = (inv.report(), inv.table());
        }
        Err(Error::Parse { file, line: 0, .. }) => prop_assert_eq!(file.as_str(), "p.npz"),
        Err(Error::Memory { .. }) => {}
        Err(e) => return Err(TestCaseError::fail(format!("unexpected error {e:?}"))),
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(1500))]

    #[test]
    fn npz_generated_inventory((z, n) in gen_npz()) {
        let inv = dataset::npz_inventory_from_bytes(&z, Path::new("g.npz"), false).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(inv.frames.len(), n);
        prop_assert_eq!(inv.missing.len(), 210 - n);
    }

    #[test]
    fn npz_mutated_never_crash((z, _) in gen_npz(), edits in proptest::collection::vec(edit(), 1..4), cmu in any::<bool>()) {
        check_npz(&mutate(z, &edits), cmu)?;
    }

    #[test]
    fn npz_seeds_mutated_never_crash(pick in any::<usize>(), edits in proptest::collection::vec(edit(), 1..4)) {
        let s = seeds("npz");
        prop_assume!(!s.is_empty());
        // The seeds' first byte picks the layout (as the fuzz target reads them).
        let m = mutate(s[pick % s.len()].clone(), &edits);
        if let Some((&sel, rest)) = m.split_first() {
            check_npz(rest, sel & 1 == 1)?;
        }
    }
}

// ------------------------------------------------------------------ regressions

/// Inputs that crashed a parser before issue 9 (`fuzz/regressions/<target>/`, the
/// fuzzer's minimised crash files): each is now a clean result or error.
fn regression_files(target: &str) -> Vec<(String, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/regressions").join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir).map(|d| d.flatten().map(|e| e.path()).collect()).unwrap_or_default();
    files.sort();
    files.iter().map(|f| (f.display().to_string(), std::fs::read(f).unwrap())).collect()
}

#[test]
fn regression_files_of_the_fuzzer() {
    let bvh = regression_files("bvh");
    assert!(bvh.len() >= 2, "fuzz/regressions/bvh is missing");
    for (name, data) in &bvh {
        check_bvh(data).unwrap_or_else(|e| panic!("{name}: {e}"));
        // Both crashed (a 97 GB allocation, `k + 2` overflowing): errors now.
        assert!(parse_bvh(std::str::from_utf8(data).unwrap(), name).is_err(), "{name}");
    }
    for (name, data) in regression_files("npy") {
        check_npy(&data).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

#[test]
fn regression_bvh_billion_frames_over_one_line() {
    let text = "HIERARCHY\nROOT r\n{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Yrotation Zrotation\n}\nMOTION\nFrames: 1000000000\nFrame Time: 0.01\n0 0 0\n";
    let e = parse_bvh(text, "big.bvh").unwrap_err().to_string();
    assert!(e.starts_with("big.bvh:8: file ends after 1 of 1000000000 frames"), "{e}");
}

#[test]
fn regression_npy_shape_beyond_payload() {
    let b = npy_bytes("<f8", false, &[1 << 40, 1 << 20], &[0; 16], 1);
    let e = npy::from_bytes(&b, "lie.npy").unwrap_err().to_string();
    assert!(e.starts_with("lie.npy:0: header shape [1099511627776, 1048576] of <f8 needs"), "{e}");
}

#[test]
fn regression_npz_member_claims_absurd_size() {
    let payload = vec![0u8; 99 * 4];
    let mut z = zip_of(&[("S1/walking_1".to_string(), npy_bytes("<f4", false, &[1, 99], &payload, 1))], true);
    // Claim 3.9 GB uncompressed in the local and central headers.
    for i in 0..z.len() - 4 {
        match &z[i..i + 4] {
            b"PK\x03\x04" => z[i + 22..i + 26].copy_from_slice(&3_900_000_000u32.to_le_bytes()),
            b"PK\x01\x02" => z[i + 24..i + 28].copy_from_slice(&3_900_000_000u32.to_le_bytes()),
            _ => {}
        }
    }
    let e = dataset::npz_inventory_from_bytes(&z, Path::new("bomb.npz"), false).unwrap_err().to_string();
    assert!(e.contains("bomb.npz:0: S1/walking_1: claims 3900000000 bytes uncompressed"), "{e}");
}
