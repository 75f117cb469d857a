#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| hrc_fuzz::checks::message::<hrc_msgs::msg::SimTruth>(data));
