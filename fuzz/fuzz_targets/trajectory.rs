#![no_main]
//! `trajectory`: see `nav_fuzz::trajectory`.
libfuzzer_sys::fuzz_target!(|data: &[u8]| nav_fuzz::trajectory(data));
