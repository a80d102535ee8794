//! npz (zip of `.npy`) bytes -> the dataset inventory (`dataset::npz_inventory_from_bytes`).
//! The first byte picks the layout (Human3.6M or CMU keys); the rest is the archive.
#![no_main]
use std::path::Path;

use humomo_core::dataset;
use humomo_core::Error;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&sel, zip)) = data.split_first() else { return };
    match dataset::npz_inventory_from_bytes(zip, Path::new("fuzz.npz"), sel & 1 == 1) {
        Ok(inv) => {
            let _ = inv.report();
            let _ = inv.table();
            for k in inv.duplicates.keys() {
                assert!(inv.frames.contains_key(k));
            }
        }
        Err(Error::Parse { file, line: 0, .. }) => assert_eq!(file, "fuzz.npz"),
        Err(Error::Memory { .. }) => {}
        Err(e) => panic!("unexpected error: {e:?}"),
    }
});
