//! TEMPORARY development job, replaced by `biodyn::fit::handle` when the
//! fit lands: a job is `(k: u64, rounds: u64)` little-endian; the result is
//! `rounds` passes of `sum_i data[i] * ((k + i + r) % 7)` as `f64` followed
//! by the index length as `u64`.

/// Computes one development job.
pub fn handle(job: &[u8], index: &[u8], data: &[f64]) -> Result<Vec<u8>, String> {
    let words: [u8; 16] = job
        .try_into()
        .map_err(|_| format!("a job is 16 bytes, got {}", job.len()))?;
    let k = u64::from_le_bytes(words[..8].try_into().unwrap_or_default());
    let rounds = u64::from_le_bytes(words[8..].try_into().unwrap_or_default());
    let mut acc = 0.0;
    for r in 0..rounds {
        for (i, x) in data.iter().enumerate() {
            acc += x * ((k + i as u64 + r) % 7) as f64;
        }
    }
    let mut out = acc.to_le_bytes().to_vec();
    out.extend((index.len() as u64).to_le_bytes());
    Ok(out)
}
