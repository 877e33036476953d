//! Agreement between simulated and measured accelerations (placeholder
//! until the metrics work lands).

/// PCC and normalised RMSD of one channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scores {
    /// Pearson correlation.
    pub pcc: f64,
    /// Normalised RMSD (seed 002 eq. 1).
    pub rmsd: f64,
}

impl Scores {
    /// From running sums over `n` samples of simulated `s` and measured `m`.
    pub fn from_sums(n: f64, s: f64, ss: f64, m: f64, mm: f64, sm: f64) -> Self {
        let cov = n * sm - s * m;
        let var = (n * ss - s * s) * (n * mm - m * m);
        let pcc = if var > 0.0 { cov / var.sqrt() } else { 0.0 };
        let rmsd = ((mm - 2.0 * sm + ss).max(0.0) / mm).sqrt();
        Scores { pcc, rmsd }
    }
}
