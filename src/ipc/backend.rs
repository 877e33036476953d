//! The fit's batch [`Backend`] on a worker [`Pool`]: jobs go out as JSON work
//! items and come back as JSON results, in job order.

use super::Pool;
use crate::fit::{Backend, FitError, Job, JobResult};

/// Runs [`Job`]s on the workers of a pool.
pub struct PoolBackend<'a> {
    /// The workers.
    pub pool: &'a mut Pool,
    /// Called with (items done, items total) as results arrive.
    pub progress: &'a dyn Fn(usize, usize),
}

impl Backend for PoolBackend<'_> {
    fn run(&mut self, jobs: &[Job]) -> Result<Vec<JobResult>, FitError> {
        let items = jobs
            .iter()
            .map(|j| serde_json::to_vec(j).map_err(|e| FitError::Job(e.to_string())))
            .collect::<Result<Vec<_>, _>>()?;
        let out = self
            .pool
            .run(items, self.progress)
            .map_err(|e| FitError::Executor(format!("{e:#}")))?;
        out.iter()
            .enumerate()
            .map(|(i, b)| {
                serde_json::from_slice(b)
                    .map_err(|e| FitError::Executor(format!("result {i} is not a job result: {e}")))
            })
            .collect()
    }
}
