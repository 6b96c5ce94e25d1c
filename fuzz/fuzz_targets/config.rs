#![no_main]
//! `config`: see `nav_fuzz::config`.
libfuzzer_sys::fuzz_target!(|data: &[u8]| nav_fuzz::config(data));
