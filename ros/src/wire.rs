//! A message as the bytes DDS carries (CDR, little endian), as hex text: for a message kept
//! in a file, exactly (NaN fields included, which JSON cannot hold).

use serde::de::DeserializeOwned;
use serde::Serialize;

/// `m` as hex of its CDR encoding.
pub fn to_hex<M: Serialize>(m: &M) -> Result<String, String> {
    let bytes = cdr_encoding::to_vec::<M, byteorder::LittleEndian>(m).map_err(|e| e.to_string())?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

/// The message [`to_hex`] wrote.
pub fn from_hex<M: DeserializeOwned>(text: &str) -> Result<M, String> {
    if !text.len().is_multiple_of(2) || !text.is_ascii() {
        return Err("not hex: odd length or not ASCII".into());
    }
    let bytes = (0..text.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&text[i..i + 2], 16).map_err(|e| format!("not hex: {e}")))
        .collect::<Result<Vec<u8>, String>>()?;
    cdr_encoding::from_bytes::<M, byteorder::LittleEndian>(&bytes)
        .map(|(m, _)| m)
        .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use formation_msgs::Certificate;

    #[test]
    fn a_certificate_round_trips_with_its_nan_fields() {
        let c = Certificate {
            scenario: "example2".into(),
            certified: true,
            c_star: 0.25,
            witness_lambda: f64::NAN,
            witness_theta: vec![-0.5, 1e-300],
            report_json: "{\"verdict\": \"certified\"}".into(),
            ..Certificate::default()
        };
        let back: Certificate = from_hex(&to_hex(&c).unwrap()).unwrap();
        assert!(back.witness_lambda.is_nan());
        let same = Certificate {
            witness_lambda: c.witness_lambda,
            ..back.clone()
        };
        assert_eq!(format!("{same:?}"), format!("{c:?}"));
        assert!(from_hex::<Certificate>("0g")
            .unwrap_err()
            .starts_with("not hex"));
        assert!(from_hex::<Certificate>("00").is_err());
    }
}
