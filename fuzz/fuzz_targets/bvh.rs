//! BVH text -> `parse_bvh` (+ forward kinematics on success).
#![no_main]
use humomo_core::bvh::parse_bvh;
use humomo_core::Error;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match parse_bvh(text, "fuzz.bvh") {
        Ok(b) => {
            assert_eq!(b.motion.len(), b.frames * b.channels());
            assert!(b.frame_time > 0.0 && b.frame_time.is_finite() && (1.0 / b.frame_time).is_finite());
            assert!(b.motion.iter().all(|v| v.is_finite()));
            let p = b.try_positions().expect("positions of a parsed file fit the budget");
            assert_eq!(p.len(), b.frames * b.joints.len() * 3);
            assert!(p.iter().all(|v| v.is_finite()), "non-finite position");
        }
        Err(Error::Parse { file, line, .. }) => {
            assert_eq!(file, "fuzz.bvh");
            assert!(line >= 1 && line <= text.lines().count() + 1, "line {line} outside the file");
        }
        Err(Error::Memory { .. }) => {}
        Err(e) => panic!("unexpected error kind: {e:?}"),
    }
});
