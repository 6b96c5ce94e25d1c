#![no_main]
//! `mcap`: see `nav_fuzz::mcap`.
libfuzzer_sys::fuzz_target!(|data: &[u8]| nav_fuzz::mcap(data));
