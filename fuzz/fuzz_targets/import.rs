#![no_main]
//! `import`: see `nav_fuzz::import`.
libfuzzer_sys::fuzz_target!(|data: &[u8]| nav_fuzz::import(data));
