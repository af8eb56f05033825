//! The `write_data` reader on arbitrary bytes (decoded as `data_file::read` decodes a file).
#![no_main]

use dem_step_monitor::dem::scene::data_file;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| {
    let text = String::from_utf8_lossy(bytes);
    if let Ok(d) = data_file::parse(&text) {
        // What the parser promises: atoms sorted by id, types within the header's count, finite
        // positive sizes.
        assert!(d.atoms.windows(2).all(|w| w[0].id < w[1].id));
        for a in &d.atoms {
            assert!(a.atom_type >= 1 && a.atom_type <= d.n_types);
            assert!(a.diameter > 0.0 && a.diameter.is_finite() && a.density > 0.0 && a.density.is_finite());
            assert!(a.x.iter().chain(&a.v).chain(&a.omega).all(|x| x.is_finite()));
        }
        assert!((0..3).all(|k| d.lo[k] < d.hi[k]));
    }
});
