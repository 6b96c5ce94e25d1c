#![no_main]
//! `frame`: see `nav_fuzz::frame`.
libfuzzer_sys::fuzz_target!(|data: &[u8]| nav_fuzz::frame(data));
