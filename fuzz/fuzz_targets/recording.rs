#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| hrc_fuzz::checks::recording(data));
