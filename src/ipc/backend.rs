//! The batch [`Backend`] on a worker [`Pool`]: items go out in the
//! envelope of [`crate::work`] (binary) and their results come back in it,
//! in item order.

use super::Pool;
use crate::work::{Backend, Batch, WorkError};
use std::any::Any;

/// Runs batches of items on the workers of a pool.
pub struct PoolBackend<'a> {
    /// The workers.
    pub pool: &'a mut Pool,
    /// Called with (items done, items total) as results arrive.
    pub progress: &'a dyn Fn(usize, usize),
}

impl Backend for PoolBackend<'_> {
    fn run(&mut self, batch: &dyn Batch) -> Result<Vec<Box<dyn Any + Send>>, WorkError> {
        let items = (0..batch.len())
            .map(|i| batch.encode(i))
            .collect::<Result<Vec<_>, _>>()?;
        let out = self
            .pool
            .run(items, self.progress)
            .map_err(|e| WorkError::Backend(Box::new(e)))?;
        out.iter()
            .enumerate()
            .map(|(i, b)| batch.decode(i, b))
            .collect()
    }
}
