//! The work envelope: typed work items, the batch backends that run them
//! (in this process, or the worker pool of [`crate::ipc`]) and one typed
//! dispatch, [`run`].
//!
//! Each kind of item is defined by its capability ([`crate::fit::GridJob`],
//! [`crate::fit::PolishJob`], [`crate::armax::ArmaxJob`]) as an [`Item`]:
//! what it computes from the published targets and how its answer is
//! checked. A backend runs a batch of one kind without knowing which
//! ([`Batch`]); [`run`] gets that kind's outputs back, checked, in item
//! order — so a caller never matches a result kind, and a result of the
//! wrong kind or count is refused here, once.
//!
//! On the wire an item travels as its kind's tag followed by the item, and
//! its output as the tag followed by the output ([`encode_tagged`]:
//! postcard, binary, every `f64` as its 8 bytes, so exact and without
//! decimal formatting or parsing); the worker side decodes any kind with
//! [`crate::jobs::handle`].

use crate::targets::TargetView;
use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::any::Any;
use std::error::Error as StdError;

/// An error of any item kind, or of a backend, kept with its source.
pub type BoxError = Box<dyn StdError + Send + Sync>;

/// A kind of work item.
pub trait Item: Serialize + DeserializeOwned + Sync {
    /// Wire tag of the kind (`Grid`, `Polish`, `Armax`).
    const KIND: &'static str;
    /// What the item computes.
    type Output: Serialize + DeserializeOwned + Send + 'static;
    /// Its errors; a failure of the backend becomes one through `From`.
    type Error: StdError + Send + Sync + From<WorkError> + 'static;

    /// Computes the item from the targets.
    fn evaluate(&self, view: &TargetView) -> Result<Self::Output, Self::Error>;

    /// Checks an answer (finite numbers, one score per point, …): what a
    /// coordinator verifies before it folds a worker's answer in; the error
    /// says what is wrong.
    fn check(&self, output: &Self::Output) -> Result<(), String>;
}

/// A failure of the envelope or of a backend.
#[derive(Debug, thiserror::Error)]
pub enum WorkError {
    /// A backend answered with another number of results than items.
    #[error("{got} results for {expected} {kind} items")]
    Count {
        /// Item kind.
        kind: &'static str,
        /// Items sent.
        expected: usize,
        /// Results received.
        got: usize,
    },
    /// An answer is not an output of its item's kind.
    #[error("result {index} is not a {kind} result: {detail}")]
    Kind {
        /// Item index in the batch.
        index: usize,
        /// Item kind.
        kind: &'static str,
        /// What was wrong.
        detail: String,
    },
    /// An answer of the right kind failed its item's check.
    #[error("{kind} item {index}: {detail}")]
    Invalid {
        /// Item index in the batch.
        index: usize,
        /// Item kind.
        kind: &'static str,
        /// What the check found.
        detail: String,
    },
    /// An item or its answer could not be encoded or decoded.
    #[error("{kind} item {index}: cannot {what}")]
    Codec {
        /// Item index in the batch.
        index: usize,
        /// Item kind.
        kind: &'static str,
        /// `encode the item`, `decode the answer`, …
        what: &'static str,
        /// The codec's error.
        #[source]
        source: postcard::Error,
    },
    /// The backend failed (a worker, the transport, a cancellation: its
    /// own error is the source).
    #[error("the batch backend failed")]
    Backend(#[source] BoxError),
    /// An item failed while the backend evaluated it; the typed dispatch
    /// hands its own error back unchanged.
    #[error(transparent)]
    Item(BoxError),
}

/// A batch of items of one kind, as a backend sees it.
pub trait Batch: Sync {
    /// The items' kind.
    fn kind(&self) -> &'static str;
    /// Number of items.
    fn len(&self) -> usize;
    /// Whether the batch is empty.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Item `i` on the wire.
    fn encode(&self, i: usize) -> Result<Vec<u8>, WorkError>;
    /// The answer to item `i` from the wire.
    fn decode(&self, i: usize, bytes: &[u8]) -> Result<Box<dyn Any + Send>, WorkError>;
    /// Evaluates item `i` here.
    fn evaluate(&self, i: usize, view: &TargetView) -> Result<Box<dyn Any + Send>, WorkError>;
}

/// The wire form of `value` of kind `kind`: the tag, then the value
/// (postcard).
pub fn encode_tagged<T: Serialize>(kind: &str, value: &T) -> Result<Vec<u8>, postcard::Error> {
    postcard::to_allocvec(&(kind, value))
}

/// Splits a message of [`encode_tagged`] into its tag and the value's bytes.
pub fn split_tagged(bytes: &[u8]) -> Result<(&str, &[u8]), postcard::Error> {
    postcard::take_from_bytes(bytes)
}

/// Decodes the value's bytes of [`split_tagged`]; bytes left over are an
/// error.
pub fn decode_value<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, postcard::Error> {
    match postcard::take_from_bytes(bytes)? {
        (value, []) => Ok(value),
        _ => Err(postcard::Error::DeserializeBadEncoding),
    }
}

/// The items of one kind as a [`Batch`].
struct Items<'a, I>(&'a [I]);

impl<I: Item> Batch for Items<'_, I> {
    fn kind(&self) -> &'static str {
        I::KIND
    }

    fn len(&self) -> usize {
        self.0.len()
    }

    fn encode(&self, i: usize) -> Result<Vec<u8>, WorkError> {
        encode_tagged(I::KIND, &self.0[i]).map_err(|source| WorkError::Codec {
            index: i,
            kind: I::KIND,
            what: "encode the item",
            source,
        })
    }

    fn decode(&self, i: usize, bytes: &[u8]) -> Result<Box<dyn Any + Send>, WorkError> {
        let kind_error = |detail: String| WorkError::Kind {
            index: i,
            kind: I::KIND,
            detail,
        };
        let (tag, value) = split_tagged(bytes).map_err(|e| kind_error(e.to_string()))?;
        if tag != I::KIND {
            return Err(kind_error(format!("it is tagged `{tag}`")));
        }
        let output: I::Output = decode_value(value).map_err(|e| kind_error(e.to_string()))?;
        Ok(Box::new(output))
    }

    fn evaluate(&self, i: usize, view: &TargetView) -> Result<Box<dyn Any + Send>, WorkError> {
        match self.0[i].evaluate(view) {
            Ok(output) => Ok(Box::new(output)),
            Err(e) => Err(WorkError::Item(Box::new(e))),
        }
    }
}

/// Runs batches of items: in this process ([`LocalBackend`]) or on the
/// worker pool (`ipc::PoolBackend`).
pub trait Backend {
    /// Evaluates every item of `batch`; `answers[i]` answers item `i`.
    fn run(&mut self, batch: &dyn Batch) -> Result<Vec<Box<dyn Any + Send>>, WorkError>;
}

/// Evaluates items in this process, in parallel with rayon.
pub struct LocalBackend<'a> {
    /// The targets.
    pub view: TargetView<'a>,
}

impl Backend for LocalBackend<'_> {
    fn run(&mut self, batch: &dyn Batch) -> Result<Vec<Box<dyn Any + Send>>, WorkError> {
        (0..batch.len())
            .into_par_iter()
            .map(|i| batch.evaluate(i, &self.view))
            .collect()
    }
}

/// Runs `items` on `backend` and returns their checked outputs in item
/// order. An item's own failure comes back as its error, unchanged; any
/// other failure (the backend, a wrong count or kind, a failed check) as a
/// [`WorkError`] converted into it.
pub fn run<I: Item>(backend: &mut dyn Backend, items: &[I]) -> Result<Vec<I::Output>, I::Error> {
    let answers = backend.run(&Items(items)).map_err(item_error::<I>)?;
    if answers.len() != items.len() {
        return Err(WorkError::Count {
            kind: I::KIND,
            expected: items.len(),
            got: answers.len(),
        }
        .into());
    }
    let mut out = Vec::with_capacity(items.len());
    for (index, (item, answer)) in items.iter().zip(answers).enumerate() {
        let output = *answer
            .downcast::<I::Output>()
            .map_err(|_| WorkError::Kind {
                index,
                kind: I::KIND,
                detail: "another kind of output".into(),
            })?;
        item.check(&output).map_err(|detail| WorkError::Invalid {
            index,
            kind: I::KIND,
            detail,
        })?;
        out.push(output);
    }
    Ok(out)
}

/// A backend's error as the item's: its own error back, the rest wrapped.
fn item_error<I: Item>(e: WorkError) -> I::Error {
    match e {
        WorkError::Item(inner) => match inner.downcast::<I::Error>() {
            Ok(own) => *own,
            Err(other) => WorkError::Item(other).into(),
        },
        e => e.into(),
    }
}
