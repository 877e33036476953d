//! A campaign's progress: bars on a terminal, lines in logs.

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::Duration;

/// Progress: a bar for the campaign and a spinner for the running item
/// on a terminal; a line per item otherwise.
pub(super) struct Progress {
    bars: Option<(MultiProgress, ProgressBar, ProgressBar)>,
    total: usize,
}

impl Progress {
    pub(super) fn new(total: usize) -> Progress {
        let bars = std::io::stderr().is_terminal().then(|| {
            let multi = MultiProgress::new();
            let all = multi.add(ProgressBar::new(total as u64));
            all.set_style(
                ProgressStyle::with_template(
                    "campaign [{bar:30}] {pos}/{len} items, {elapsed} elapsed, ETA {eta}",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            let item = multi.add(ProgressBar::new_spinner());
            item.set_style(
                ProgressStyle::with_template("{spinner} {prefix} {elapsed}: {wide_msg}")
                    .unwrap_or_else(|_| ProgressStyle::default_spinner()),
            );
            item.enable_steady_tick(Duration::from_millis(200));
            (multi, all, item)
        });
        Progress { bars, total }
    }

    pub(super) fn start(&self, n: usize, key: &str) {
        match &self.bars {
            Some((_, _, item)) => {
                item.reset_elapsed();
                item.set_prefix(key.to_string());
                item.set_message("starting");
            }
            None => eprintln!("campaign: [{n}/{}] {key}: started", self.total),
        }
    }

    /// The item's latest line of output.
    pub(super) fn line(&self, text: &str) {
        if let Some((_, _, item)) = &self.bars {
            item.set_message(text.to_string());
        }
    }

    pub(super) fn finish(&self, n: usize, key: &str, outcome: &str) {
        match &self.bars {
            Some((multi, all, _)) => {
                let _ = multi.println(format!("{key}: {outcome}"));
                all.inc(1);
            }
            None => eprintln!("campaign: [{n}/{}] {key}: {outcome}", self.total),
        }
    }

    pub(super) fn clear(&self) {
        if let Some((_, all, item)) = &self.bars {
            item.finish_and_clear();
            all.finish_and_clear();
        }
    }
}
