#![no_main]
//! `campaign`: see `nav_fuzz::campaign`.
libfuzzer_sys::fuzz_target!(|data: &[u8]| nav_fuzz::campaign(data));
