//! Per-channel sensor bias: the mean of the at-rest / cruising part before
//! the event (shared/DATASET_FORMAT.md: "a raw recording may still carry a
//! constant sensor bias per channel ... the first part of a trial is the
//! vehicle at rest or cruising before the event").

/// Mean of `x[..end]`, the pre-event window; `None` if it is empty or
/// longer than `x`.
pub fn pre_event_mean(x: &[f64], end: usize) -> Option<f64> {
    if end == 0 || end > x.len() {
        return None;
    }
    Some(x[..end].iter().sum::<f64>() / end as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_of_the_pre_event_window_only() {
        let x = vec![1.0, 3.0, 2.0, 10.0, 12.0];
        assert_eq!(pre_event_mean(&x, 3), Some(2.0));
        assert_eq!(pre_event_mean(&x, 0), None);
        assert_eq!(pre_event_mean(&x, 6), None);
    }
}
