//! BVH (Biovision hierarchy) motion files: parser and forward kinematics.
//!
//! The parser reads the `HIERARCHY` (ROOT / JOINT / End Site blocks with
//! `OFFSET` and `CHANNELS`) and the `MOTION` section (`Frames:`, `Frame Time:`,
//! one line of channel values per frame). Line endings may be LF, CRLF or
//! mixed. Errors name the file and the 1-based line.
//!
//! Nothing read from the file sizes an allocation before it is checked: the
//! `Frames:` count must not exceed the motion lines the file holds, and the
//! motion buffer and the positions of [`Bvh::positions`] are checked against
//! the memory budget ([`crate::memory`]). Values so large that forward
//! kinematics would overflow to infinity (sums of offsets and translations
//! beyond 1e300) are a parse error, so positions are always finite.
//!
//! Forward kinematics follows the BVH convention: a joint's local transform is
//! the translation by its offset (plus any position channels) followed by the
//! rotations in the order the channels list them, in degrees, with column
//! vectors (`v_parent = T R_1 R_2 R_3 v_local`). Positions are in file units.

use std::path::Path;

use crate::error::{Error, Result};
use crate::memory;

/// The largest sum of absolute offsets and position channels that forward
/// kinematics accepts (well below `f64::MAX`, so positions stay finite).
const MAX_EXTENT: f64 = 1e300;

/// One rotation or position channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    Xposition,
    Yposition,
    Zposition,
    Xrotation,
    Yrotation,
    Zrotation,
}

/// A joint of the hierarchy (End Sites are kept as `end_site` offsets).
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    pub name: String,
    /// Index of the parent joint, `None` for the root.
    pub parent: Option<usize>,
    pub offset: [f64; 3],
    pub channels: Vec<Channel>,
    /// Offset of this joint's End Site, if it has one.
    pub end_site: Option<[f64; 3]>,
    /// Index of this joint's first channel in a motion line.
    pub first_channel: usize,
}

/// A parsed BVH file.
#[derive(Debug, Clone, PartialEq)]
pub struct Bvh {
    pub joints: Vec<Joint>,
    pub frames: usize,
    /// Seconds per frame.
    pub frame_time: f64,
    /// `frames x channels` values, row-major.
    pub motion: Vec<f64>,
}

impl Bvh {
    /// Total channels per frame.
    pub fn channels(&self) -> usize {
        self.joints.iter().map(|j| j.channels.len()).sum()
    }

    /// Joint positions `(frames, joints, 3)` in file units, row-major.
    ///
    /// For a `Bvh` from [`parse_bvh`] the size was checked against the memory
    /// budget when it was parsed; [`Bvh::try_positions`] checks it again.
    pub fn positions(&self) -> Vec<f64> {
        let (nj, nc) = (self.joints.len(), self.channels());
        let mut out = vec![0.0; self.frames * nj * 3];
        let mut global = vec![[[0.0f64; 4]; 3]; nj];
        for f in 0..self.frames {
            let vals = &self.motion[f * nc..(f + 1) * nc];
            for (j, joint) in self.joints.iter().enumerate() {
                let mut local = identity();
                let mut t = joint.offset;
                let chans = &vals[joint.first_channel..joint.first_channel + joint.channels.len()];
                for (c, v) in joint.channels.iter().zip(chans) {
                    match c {
                        Channel::Xposition => t[0] += v,
                        Channel::Yposition => t[1] += v,
                        Channel::Zposition => t[2] += v,
                        Channel::Xrotation => local = mul(&local, &rot(0, *v)),
                        Channel::Yrotation => local = mul(&local, &rot(1, *v)),
                        Channel::Zrotation => local = mul(&local, &rot(2, *v)),
                    }
                }
                for (r, tr) in local.iter_mut().zip(t) {
                    r[3] = tr;
                }
                global[j] = match joint.parent {
                    None => local,
                    Some(p) => mul(&global[p], &local),
                };
                let o = &mut out[(f * nj + j) * 3..(f * nj + j) * 3 + 3];
                for (k, v) in o.iter_mut().enumerate() {
                    *v = global[j][k][3];
                }
            }
        }
        out
    }

    /// [`Bvh::positions`], with its size checked against the memory budget
    /// first (an [`Error::Memory`] instead of an abort).
    pub fn try_positions(&self) -> Result<Vec<f64>> {
        positions_fit(self.frames, self.joints.len(), "BVH positions")?;
        Ok(self.positions())
    }
}

/// Check that `frames x joints x 3` positions fit the memory budget.
fn positions_fit(frames: usize, joints: usize, what: &str) -> Result<()> {
    let n = (frames as u128) * (joints as u128) * 3;
    if usize::try_from(n).is_err() {
        return Err(Error::Memory { what: what.into(), bytes: u64::MAX, limit: memory::limit(), origin: "more than can be addressed" });
    }
    memory::check_elems::<f64>(n, what)
}

type M34 = [[f64; 4]; 3];

fn identity() -> M34 {
    [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]]
}

/// Rotation by `deg` degrees about axis 0 (x), 1 (y) or 2 (z), as an affine 3x4.
fn rot(axis: usize, deg: f64) -> M34 {
    let (s, c) = deg.to_radians().sin_cos();
    match axis {
        0 => [[1.0, 0.0, 0.0, 0.0], [0.0, c, -s, 0.0], [0.0, s, c, 0.0]],
        1 => [[c, 0.0, s, 0.0], [0.0, 1.0, 0.0, 0.0], [-s, 0.0, c, 0.0]],
        _ => [[c, -s, 0.0, 0.0], [s, c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]],
    }
}

/// Affine product `a * b` (both 3x4 with an implicit last row 0 0 0 1).
fn mul(a: &M34, b: &M34) -> M34 {
    let mut o = [[0.0; 4]; 3];
    for i in 0..3 {
        for j in 0..4 {
            o[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j] + if j == 3 { a[i][3] } else { 0.0 };
        }
    }
    o
}

struct Lines<'a> {
    source: &'a str,
    it: std::iter::Enumerate<std::str::Lines<'a>>,
    line: usize,
}

impl<'a> Lines<'a> {
    /// The next non-empty line, trimmed, with its number.
    fn next(&mut self) -> Option<(usize, &'a str)> {
        for (k, l) in self.it.by_ref() {
            let t = l.trim();
            if !t.is_empty() {
                self.line = k + 1;
                return Some((k + 1, t));
            }
        }
        None
    }
    fn err(&self, line: usize, msg: impl Into<String>) -> Error {
        Error::Parse { file: self.source.to_string(), line, msg: msg.into() }
    }
    fn expect(&mut self, what: &str) -> Result<(usize, &'a str)> {
        let last = self.line;
        self.next().ok_or_else(|| self.err(last + 1, format!("unexpected end of file, expected {what}")))
    }
}

fn floats(l: &Lines, line: usize, parts: &[&str], n: usize, what: &str) -> Result<Vec<f64>> {
    if parts.len() != n {
        return Err(l.err(line, format!("{what}: expected {n} numbers, got {}", parts.len())));
    }
    parts
        .iter()
        .map(|p| {
            let v: f64 = p.parse().map_err(|_| l.err(line, format!("{what}: not a number: {p:?}")))?;
            if !v.is_finite() {
                return Err(l.err(line, format!("{what}: NaN or infinite value")));
            }
            Ok(v)
        })
        .collect()
}

/// Parse BVH text; `source` names the file in errors.
pub fn parse_bvh(text: &str, source: &str) -> Result<Bvh> {
    let mut l = Lines { source, it: text.lines().enumerate(), line: 0 };
    let (n, t) = l.expect("HIERARCHY")?;
    if t != "HIERARCHY" {
        return Err(l.err(n, format!("expected HIERARCHY, got {t:?}")));
    }
    let mut joints: Vec<Joint> = Vec::new();
    // Stack of open blocks: Some(joint index) or None for an End Site.
    let mut stack: Vec<Option<usize>> = Vec::new();
    let mut pending: Option<Option<usize>> = None; // a block header waiting for '{'
    let mut nchan = 0usize;
    loop {
        let (n, t) = l.expect("MOTION")?;
        let parts: Vec<&str> = t.split_whitespace().collect();
        if pending.is_some() && parts[0] != "{" {
            return Err(l.err(n, format!("expected '{{' after a ROOT, JOINT or End Site header, got {t:?}")));
        }
        match parts[0] {
            "ROOT" | "JOINT" => {
                if parts.len() < 2 {
                    return Err(l.err(n, format!("{} without a name", parts[0])));
                }
                if (parts[0] == "ROOT") != stack.is_empty() {
                    return Err(l.err(n, "ROOT must be the outermost block and JOINT must be inside one"));
                }
                let parent = stack.last().copied().flatten();
                if !stack.is_empty() && parent.is_none() {
                    return Err(l.err(n, "a JOINT inside an End Site"));
                }
                joints.push(Joint {
                    name: parts[1..].join(" "),
                    parent,
                    offset: [0.0; 3],
                    channels: vec![],
                    end_site: None,
                    first_channel: 0,
                });
                pending = Some(Some(joints.len() - 1));
            }
            "End" => {
                if stack.last().copied().flatten().is_none() {
                    return Err(l.err(n, "End Site outside a joint"));
                }
                pending = Some(None);
            }
            "{" => match pending.take() {
                Some(b) => stack.push(b),
                None => return Err(l.err(n, "'{' without a ROOT, JOINT or End Site header")),
            },
            "}" => {
                if stack.pop().is_none() {
                    return Err(l.err(n, "unbalanced '}'"));
                }
            }
            "OFFSET" => {
                let v = floats(&l, n, &parts[1..], 3, "OFFSET")?;
                let o = [v[0], v[1], v[2]];
                match stack.last() {
                    Some(Some(j)) => joints[*j].offset = o,
                    Some(None) => {
                        let j = stack[stack.len() - 2].ok_or_else(|| l.err(n, "End Site outside a joint"))?;
                        joints[j].end_site = Some(o);
                    }
                    None => return Err(l.err(n, "OFFSET outside a block")),
                }
            }
            "CHANNELS" => {
                let j = match stack.last() {
                    Some(Some(j)) => *j,
                    _ => return Err(l.err(n, "CHANNELS outside a joint")),
                };
                let k: usize = parts.get(1).and_then(|p| p.parse().ok()).ok_or_else(|| l.err(n, "CHANNELS: missing count"))?;
                // `parts.len() >= 2` here; `k + 2` could overflow.
                if parts.len() - 2 != k {
                    return Err(l.err(n, format!("CHANNELS: count {k} but {} names", parts.len() - 2)));
                }
                let mut ch = Vec::with_capacity(k);
                for p in &parts[2..] {
                    ch.push(match *p {
                        "Xposition" => Channel::Xposition,
                        "Yposition" => Channel::Yposition,
                        "Zposition" => Channel::Zposition,
                        "Xrotation" => Channel::Xrotation,
                        "Yrotation" => Channel::Yrotation,
                        "Zrotation" => Channel::Zrotation,
                        other => return Err(l.err(n, format!("CHANNELS: unknown channel {other:?}"))),
                    });
                }
                if !joints[j].channels.is_empty() {
                    return Err(l.err(n, format!("CHANNELS given twice for joint {:?}", joints[j].name)));
                }
                joints[j].first_channel = nchan;
                nchan += k;
                joints[j].channels = ch;
            }
            "MOTION" => {
                if !stack.is_empty() || pending.is_some() {
                    return Err(l.err(n, "MOTION before the hierarchy's blocks are closed"));
                }
                break;
            }
            other => return Err(l.err(n, format!("unexpected {other:?} in HIERARCHY"))),
        }
    }
    if joints.is_empty() {
        return Err(l.err(l.line, "no joints in HIERARCHY"));
    }
    let (n, t) = l.expect("Frames:")?;
    let frames_line = n;
    let frames: usize = t
        .strip_prefix("Frames:")
        .and_then(|r| r.trim().parse().ok())
        .ok_or_else(|| l.err(n, format!("expected 'Frames: N', got {t:?}")))?;
    let (n, t) = l.expect("Frame Time:")?;
    let frame_time: f64 = t
        .strip_prefix("Frame Time:")
        .and_then(|r| r.trim().parse().ok())
        // (1 / v: the frame rate, must be finite too: no subnormal frame times.)
        .filter(|v: &f64| *v > 0.0 && v.is_finite() && (1.0 / *v).is_finite())
        .ok_or_else(|| l.err(n, format!("expected 'Frame Time: seconds > 0', got {t:?}")))?;
    // The header's count is checked against what the file holds before it
    // sizes anything: one non-empty line per frame, `nchan` numbers a line.
    let (mut remaining, mut numbers) = (0usize, 0usize);
    for (_, s) in l.it.clone() {
        let k = s.split_whitespace().count();
        remaining += usize::from(k > 0);
        numbers += k;
    }
    if frames > remaining {
        return Err(l.err(
            frames_line,
            format!("file ends after {remaining} of {frames} frames (the header says 'Frames: {frames}' but only {remaining} motion lines follow)"),
        ));
    }
    let values = frames.checked_mul(nchan).ok_or_else(|| l.err(frames_line, format!("'Frames: {frames}' x {nchan} channels overflows")))?;
    // Reserve no more values than the file holds numbers (a short line is
    // reported below, at its line).
    let mut motion = memory::try_vec::<f64>(values.min(numbers), &format!("{source}: {frames} frames x {nchan} channels"))?;
    for f in 0..frames {
        let (n, t) = l.next().ok_or_else(|| l.err(l.line + 1, format!("file ends after {f} of {frames} frames")))?;
        let parts: Vec<&str> = t.split_whitespace().collect();
        motion.extend(floats(&l, n, &parts, nchan, "motion line")?);
    }
    if let Some((n, _)) = l.next() {
        return Err(l.err(n, format!("more motion lines than 'Frames: {frames}'")));
    }
    // Bound the translations forward kinematics adds up, so positions stay finite.
    let mut extent: f64 = joints.iter().map(|j| j.offset.iter().map(|v| v.abs()).sum::<f64>()).sum();
    let pos_cols: Vec<usize> = joints
        .iter()
        .flat_map(|j| {
            j.channels
                .iter()
                .enumerate()
                .filter(|(_, c)| matches!(c, Channel::Xposition | Channel::Yposition | Channel::Zposition))
                .map(move |(k, _)| j.first_channel + k)
        })
        .collect();
    if !pos_cols.is_empty() && nchan > 0 {
        let worst = motion.chunks_exact(nchan).map(|row| pos_cols.iter().map(|&c| row[c].abs()).sum::<f64>()).fold(0.0, f64::max);
        extent += worst;
    }
    if extent.is_nan() || extent > MAX_EXTENT {
        return Err(l.err(l.line, format!("offsets and translations add up to {extent:e}, too large for forward kinematics")));
    }
    // A well-formed file can still need more memory for its positions than
    // there is: many joints without channels over many frames.
    positions_fit(frames, joints.len(), &format!("{source}: positions of {frames} frames x {} joints", joints.len()))?;
    Ok(Bvh { joints, frames, frame_time, motion })
}

/// Read and parse a BVH file: a regular file, its length checked against the
/// memory budget before it is read. Errors name the file.
pub fn read_bvh(path: &Path) -> Result<Bvh> {
    let shown = path.display().to_string();
    let bytes = crate::npy::read_file(path, &shown)?;
    let text = std::str::from_utf8(&bytes).map_err(|e| Error::Parse {
        file: shown.clone(),
        line: 1 + bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count(),
        msg: "not UTF-8 text".into(),
    })?;
    parse_bvh(text, &shown)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TINY: &str = "HIERARCHY\r\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n JOINT Leg\n {\n  OFFSET 0 -10 0\n  CHANNELS 3 Zrotation Yrotation Xrotation\n  End Site\n  {\n   OFFSET 0 -5 0\n  }\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n1 2 3 0 0 0 0 0 0\n0 0 0 90 0 0 0 0 0\n";

    #[test]
    fn parses_and_runs_fk() {
        let b = parse_bvh(TINY, "tiny.bvh").unwrap();
        assert_eq!((b.joints.len(), b.frames, b.channels()), (2, 2, 9));
        assert_eq!(b.joints[1].parent, Some(0));
        assert_eq!(b.joints[1].end_site, Some([0.0, -5.0, 0.0]));
        let p = b.positions();
        // Frame 0: root translated by (1, 2, 3); the leg hangs 10 below.
        assert_eq!(&p[0..6], &[1.0, 2.0, 3.0, 1.0, -8.0, 3.0]);
        // Frame 1: root rotated 90 degrees about z: (0, -10, 0) -> (10, 0, 0).
        assert!((p[9] - 10.0).abs() < 1e-12 && p[10].abs() < 1e-12);
    }

    #[test]
    fn errors_name_file_and_line() {
        let bad = TINY.replace("1 2 3 0 0 0 0 0 0", "1 2 3 0 0 0 0 0");
        match parse_bvh(&bad, "tiny.bvh") {
            Err(Error::Parse { file, line, .. }) => assert_eq!((file.as_str(), line), ("tiny.bvh", 19)),
            other => panic!("{other:?}"),
        }
        assert!(parse_bvh(&TINY.replace("0 0 0 90 0 0 0 0 0\n", ""), "t").is_err());
        assert!(parse_bvh(&TINY.replace("OFFSET 0 -10 0", "OFFSET 0 nan 0"), "t").is_err());
        assert!(parse_bvh(&TINY.replacen("}\n", "", 1), "t").is_err());
    }

    #[test]
    fn huge_frame_count_is_an_error_not_an_allocation() {
        // Issue 9: `Frames: 1000000000` over one motion line used to reserve 48 GB.
        let bad = TINY.replace("Frames: 2", "Frames: 1000000000").replace("0 0 0 90 0 0 0 0 0\n", "");
        let e = parse_bvh(&bad, "huge.bvh").unwrap_err();
        let m = e.to_string();
        assert!(m.starts_with("huge.bvh:17: file ends after 1 of 1000000000 frames"), "{m}");
        let e = parse_bvh(&TINY.replace("Frames: 2", "Frames: 18446744073709551615"), "max.bvh").unwrap_err();
        assert!(matches!(e, Error::Parse { line: 17, .. }), "{e}");
        assert!(parse_bvh(&TINY.replace("Frames: 2", "Frames: 18446744073709551616"), "t").is_err());
        // A frame time whose rate 1 / t overflows.
        assert!(parse_bvh(&TINY.replace("Frame Time: 0.5", "Frame Time: 1e-320"), "t").is_err());
    }

    #[test]
    fn hostile_counts_and_values_are_errors() {
        // A channel count near usize::MAX must not overflow `k + 2`.
        let bad = TINY.replace("CHANNELS 3 Zrotation", "CHANNELS 18446744073709551615 Zrotation");
        assert!(parse_bvh(&bad, "t").unwrap_err().to_string().contains("CHANNELS: count"));
        // CHANNELS twice for one joint.
        let bad = TINY.replace("  CHANNELS 3 Zrotation Yrotation Xrotation\n", "  CHANNELS 1 Zrotation\n  CHANNELS 2 Yrotation Xrotation\n");
        assert!(parse_bvh(&bad, "t").unwrap_err().to_string().contains("CHANNELS given twice"));
        // Finite values whose forward kinematics would overflow to inf / NaN.
        let bad = TINY.replace("OFFSET 0 -10 0", "OFFSET 0 -1e308 0").replace("1 2 3 0", "1e308 2 3 0");
        let e = parse_bvh(&bad, "big.bvh").unwrap_err().to_string();
        assert!(e.contains("too large for forward kinematics"), "{e}");
        // Large but sane values still parse and give finite positions.
        let ok = TINY.replace("OFFSET 0 -10 0", "OFFSET 0 -1e200 0");
        assert!(parse_bvh(&ok, "t").unwrap().try_positions().unwrap().iter().all(|v| v.is_finite()));
    }

    #[test]
    fn many_channels_over_many_short_lines_reserve_only_what_is_there() {
        // 20000 channels declared, 20000 one-number lines: 400 M values (3.2 GB)
        // claimed by a 140 kB file; the error is the first short line, and the
        // reservation is bounded by the 20000 numbers present.
        let chans = "Xrotation ".repeat(20_000);
        let text = format!(
            "HIERARCHY\nROOT r\n{{\n OFFSET 0 0 0\n CHANNELS 20000 {chans}\n}}\nMOTION\nFrames: 20000\nFrame Time: 0.1\n{}",
            "0\n".repeat(20_000)
        );
        let e = parse_bvh(&text, "wide.bvh").unwrap_err().to_string();
        assert!(e.starts_with("wide.bvh:10: motion line: expected 20000 numbers, got 1"), "{e}");
    }

    #[test]
    fn positions_over_the_budget_are_a_memory_error() {
        // Many joints without channels and many frames: positions are
        // frames x joints x 3 even though the file is small. Checked through
        // `try_positions` on a hand-made Bvh (the budget is the system's here).
        let b = Bvh {
            joints: vec![Joint { name: "j".into(), parent: None, offset: [0.0; 3], channels: vec![], end_site: None, first_channel: 0 }; 1 << 20],
            frames: 1 << 30,
            frame_time: 0.1,
            motion: vec![],
        };
        assert!(matches!(b.try_positions(), Err(Error::Memory { .. })));
    }

    #[test]
    fn read_bvh_checks_the_file() {
        let dir = std::env::temp_dir().join(format!("humomo-bvh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("t.bvh");
        std::fs::write(&p, TINY).unwrap();
        assert_eq!(read_bvh(&p).unwrap().frames, 2);
        std::fs::write(&p, b"HIERARCHY\n\xff\xfe\n").unwrap();
        let e = read_bvh(&p).unwrap_err().to_string();
        assert!(e.ends_with("t.bvh:2: not UTF-8 text"), "{e}");
        assert!(read_bvh(Path::new("/dev/zero")).unwrap_err().to_string().contains("not a regular file"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
