//! Borrowed, validated views of sequences.

use crate::error::{Error, Result};

/// A borrowed sequence of `frames` frames of `features` values each, stored
/// row-major (frame after frame) in `f64`. Construction checks the buffer size,
/// emptiness and finiteness, so kernels can assume a valid input.
#[derive(Debug, Clone, Copy)]
pub struct Seq<'a> {
    data: &'a [f64],
    frames: usize,
    features: usize,
}

impl<'a> Seq<'a> {
    /// Validate `data` as a `(frames, features)` row-major sequence. `arg` names
    /// the argument in error messages.
    pub fn new(arg: &str, data: &'a [f64], frames: usize, features: usize) -> Result<Self> {
        let s = Self::new_finite(arg, data, frames, features)?;
        if let Some(k) = first_non_finite(data) {
            return Err(Error::NonFinite { arg: arg.into(), frame: k / features, feature: k % features });
        }
        Ok(s)
    }

    /// [`Seq::new`] for a buffer whose values the caller has just checked to be
    /// finite (a copy that checked each block as it wrote it, while the block was
    /// still in cache): the size and emptiness are checked, finiteness is not.
    /// A non-finite value passed here is not unsafe, only a meaningless result.
    pub fn new_finite(arg: &str, data: &'a [f64], frames: usize, features: usize) -> Result<Self> {
        if frames == 0 || features == 0 {
            return Err(Error::Empty { arg: arg.into(), frames, features });
        }
        if data.len() != frames * features {
            return Err(Error::shape(
                arg,
                format!("buffer of {} values does not hold {frames}x{features}", data.len()),
            ));
        }
        Ok(Seq { data, frames, features })
    }

    /// Number of frames (rows).
    #[inline]
    pub fn frames(&self) -> usize {
        self.frames
    }
    /// Number of features per frame (columns).
    #[inline]
    pub fn features(&self) -> usize {
        self.features
    }
    /// The row-major values.
    #[inline]
    pub fn data(&self) -> &'a [f64] {
        self.data
    }
    /// Frame `i` as a slice of `features` values.
    #[inline]
    pub fn frame(&self, i: usize) -> &'a [f64] {
        &self.data[i * self.features..(i + 1) * self.features]
    }
}

/// The position of the first NaN or infinity in `data`, if any. Blocks of 64
/// values are folded without an early exit (so the all-finite case, the
/// common one, is vectorised), and only a block that holds one is searched.
pub fn first_non_finite(data: &[f64]) -> Option<usize> {
    const B: usize = 64;
    for (b, block) in data.chunks(B).enumerate() {
        // |v| < inf is false exactly for NaN and +-inf.
        if !block.iter().fold(true, |ok, v| ok & (v.abs() < f64::INFINITY)) {
            return block.iter().position(|v| !v.is_finite()).map(|k| b * B + k);
        }
    }
    None
}

/// Check that two sequences have the same number of features.
pub(crate) fn same_features(x: &Seq, y: &Seq, xa: &str, ya: &str) -> Result<()> {
    if x.features() != y.features() {
        return Err(Error::shape(
            ya,
            format!(
                "has {} features per frame but {xa} has {}; both must be (frames, features) with equal features",
                y.features(),
                x.features()
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The blocked search agrees with a plain scan for every position, value and
    /// length around the block size (first NaN, +inf or -inf wins; none: None).
    #[test]
    fn first_non_finite_matches_a_plain_scan() {
        for len in [0usize, 1, 7, 63, 64, 65, 128, 200] {
            let clean: Vec<f64> = (0..len).map(|i| (i as f64 - 50.0) * 1e300).collect();
            assert_eq!(first_non_finite(&clean), None, "len {len}");
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                for at in 0..len {
                    let mut v = clean.clone();
                    v[at] = bad;
                    if at + 3 < len {
                        v[at + 3] = f64::NAN; // a later one does not win
                    }
                    assert_eq!(first_non_finite(&v), Some(at), "len {len}, {bad} at {at}");
                    assert_eq!(first_non_finite(&v), v.iter().position(|x| !x.is_finite()));
                }
            }
        }
        // The largest finite values and subnormals are finite.
        assert_eq!(first_non_finite(&[f64::MAX, f64::MIN, f64::MIN_POSITIVE / 2.0, -0.0]), None);
    }

    #[test]
    fn new_reports_the_first_non_finite_value_by_frame_and_feature() {
        let mut v = vec![0.0; 3 * 70];
        v[2 * 70 + 5] = f64::NAN;
        match Seq::new("x", &v, 3, 70) {
            Err(Error::NonFinite { arg, frame, feature }) => assert_eq!((arg.as_str(), frame, feature), ("x", 2, 5)),
            other => panic!("expected NonFinite, got {other:?}"),
        }
        // new_finite checks the shape only.
        assert!(Seq::new_finite("x", &v, 3, 70).is_ok());
        assert!(matches!(Seq::new_finite("x", &v, 2, 70), Err(Error::Shape { .. })));
        assert!(matches!(Seq::new_finite("x", &[], 0, 70), Err(Error::Empty { .. })));
    }
}
