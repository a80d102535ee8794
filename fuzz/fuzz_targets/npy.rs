//! `.npy` bytes -> `npy::from_bytes`.
#![no_main]
use humomo_core::npy;
use humomo_core::Error;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    match npy::from_bytes(data, "fuzz.npy") {
        Ok((values, shape)) => {
            assert_eq!(values.len(), shape.iter().product::<usize>());
            let h = npy::parse_header(data, "fuzz.npy").expect("header parsed once");
            assert_eq!(data.len() - h.data_offset, values.len() * h.dtype.size);
        }
        Err(Error::Parse { file, line: 0, .. }) => assert_eq!(file, "fuzz.npy"),
        Err(Error::Memory { .. }) => {}
        Err(e) => panic!("unexpected error: {e:?}"),
    }
});
