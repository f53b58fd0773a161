//! The ASF and AMC readers never panic on any input. The input is split at the first NUL
//! byte into an ASF part and an AMC part; when the ASF part is not a valid skeleton, a fixed
//! small skeleton is used so the AMC reader is still exercised.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mocapdb::formats::{parse_amc, parse_asf};

const ASF: &str = ":units\n angle deg\n:root\n order TX TY TZ RX RY RZ\n axis XYZ\n:bonedata\n begin\n name a\n direction 0 1 0\n length 1\n axis 0 0 30 XYZ\n dof rx rz\n end\n begin\n name b\n direction 1 0 0\n length 2\n axis 0 0 0 XYZ\n dof ry\n end\n:hierarchy\n begin\n root a\n a b\n end\n";

fuzz_target!(|data: &[u8]| {
    let (asf_part, amc_part) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (data, data),
    };
    let asf = parse_asf(asf_part, "fuzz.asf").or_else(|_| parse_asf(ASF.as_bytes(), "fixed.asf"));
    if let Ok(asf) = asf {
        let _ = parse_amc(amc_part, &asf, 120.0, "fuzz", "fuzz.amc");
    }
});
