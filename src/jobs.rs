//! Every kind of work item a worker evaluates: the registry behind the
//! envelope of [`crate::work`] (the kind's tag, then the item, on the wire).
//!
//! A new kind is an [`Item`] in its capability's module plus one variant
//! here, named by its [`Item::KIND`].

use crate::armax::ArmaxJob;
use crate::fit::{GridJob, LmJob, PolishJob, ScoreJob};
use crate::targets::TargetView;
use crate::work::{decode_value, encode_tagged, split_tagged, BoxError, Item};
use serde::{Deserialize, Serialize};

/// Any work item, as it travels.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Job {
    /// [`GridJob`].
    Grid(GridJob),
    /// [`ScoreJob`].
    Score(ScoreJob),
    /// [`PolishJob`].
    Polish(PolishJob),
    /// [`ArmaxJob`].
    Armax(ArmaxJob),
    /// [`LmJob`].
    Lm(LmJob),
}

impl Job {
    /// The job on the wire, as the envelope of [`crate::work`] sends it.
    pub fn encode(&self) -> Result<Vec<u8>, postcard::Error> {
        match self {
            Job::Grid(item) => encode_tagged(GridJob::KIND, item),
            Job::Score(item) => encode_tagged(ScoreJob::KIND, item),
            Job::Polish(item) => encode_tagged(PolishJob::KIND, item),
            Job::Armax(item) => encode_tagged(ArmaxJob::KIND, item),
            Job::Lm(item) => encode_tagged(LmJob::KIND, item),
        }
    }

    /// A job from the wire: its tag names the kind.
    pub fn decode(bytes: &[u8]) -> Result<Job, HandleError> {
        let (tag, value) = split_tagged(bytes).map_err(HandleError::Decode)?;
        let job = match tag {
            GridJob::KIND => decode_value(value).map(Job::Grid),
            ScoreJob::KIND => decode_value(value).map(Job::Score),
            PolishJob::KIND => decode_value(value).map(Job::Polish),
            ArmaxJob::KIND => decode_value(value).map(Job::Armax),
            LmJob::KIND => decode_value(value).map(Job::Lm),
            other => return Err(HandleError::Kind(other.to_string())),
        };
        job.map_err(HandleError::Decode)
    }
}

/// Why a worker could not answer an item.
#[derive(Debug, thiserror::Error)]
pub enum HandleError {
    /// The bytes are not a job.
    #[error("undecodable job")]
    Decode(#[source] postcard::Error),
    /// The job's tag names no known kind.
    #[error("unknown job kind `{0}`")]
    Kind(String),
    /// The item failed (its own error).
    #[error(transparent)]
    Item(BoxError),
    /// The output could not be encoded.
    #[error("cannot encode the result")]
    Encode(#[source] postcard::Error),
}

fn answer<I: Item>(item: &I, view: &TargetView) -> Result<Vec<u8>, HandleError> {
    let output = item
        .evaluate(view)
        .map_err(|e| HandleError::Item(Box::new(e)))?;
    encode_tagged(I::KIND, &output).map_err(HandleError::Encode)
}

/// Decodes a job, evaluates it and encodes its output: the whole of a
/// worker's science.
pub fn handle(job: &[u8], view: &TargetView) -> Result<Vec<u8>, HandleError> {
    match Job::decode(job)? {
        Job::Grid(item) => answer(&item, view),
        Job::Score(item) => answer(&item, view),
        Job::Polish(item) => answer(&item, view),
        Job::Armax(item) => answer(&item, view),
        Job::Lm(item) => answer(&item, view),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::armax::{ArmaxOptions, Orders};
    use crate::fit::{ModelSpec, Objective};

    /// The registry's variant names are the kinds' wire tags: an item
    /// encoded by the envelope decodes as the same item here.
    #[test]
    fn wire_tags_match_the_registry() {
        let grid = GridJob {
            model: ModelSpec::named("bump-2dof"),
            target: 0,
            free: vec!["k1".into()],
            points: vec![1.0],
            objective: Objective::pcc(&["head"]),
        };
        let polish = PolishJob {
            model: ModelSpec::named("bump-2dof"),
            target: 1,
            free: vec!["k1".into()],
            start: vec![1.0],
            lower: vec![0.5],
            upper: vec![2.0],
            max_iters: 3,
            objective: Objective::pcc(&["head"]),
        };
        let score = ScoreJob {
            model: ModelSpec::named("bump-2dof"),
            target: 2,
            free: vec!["k1".into()],
            point: vec![1.5],
            objective: Objective::pcc(&["head"]),
        };
        let armax = ArmaxJob {
            output: "head".into(),
            estimation: vec![0],
            held_out: vec![],
            orders: Orders {
                na: 1,
                nb: 1,
                nc: 0,
                nk: 1,
            },
            options: ArmaxOptions::default(),
        };
        fn wire<I: Item>(item: &I) -> Job {
            Job::decode(&encode_tagged(I::KIND, item).unwrap()).unwrap()
        }
        assert_eq!(wire(&grid), Job::Grid(grid.clone()));
        assert_eq!(wire(&score), Job::Score(score));
        assert_eq!(wire(&polish), Job::Polish(polish));
        assert_eq!(wire(&armax), Job::Armax(armax));
        // And the registry's own encoding is the envelope's.
        let job = Job::Grid(grid);
        assert_eq!(Job::decode(&job.encode().unwrap()).unwrap(), job);
    }

    /// A job of an unknown kind, or with bytes after the item, is refused
    /// rather than misread.
    #[test]
    fn unknown_kinds_and_trailing_bytes_are_refused() {
        let bad = encode_tagged("Teleport", &1u8).unwrap();
        assert!(matches!(Job::decode(&bad), Err(HandleError::Kind(k)) if k == "Teleport"));
        let mut long = encode_tagged(
            "Grid",
            &GridJob {
                model: ModelSpec::named("bump-2dof"),
                target: 0,
                free: vec!["k1".into()],
                points: vec![1.0],
                objective: Objective::pcc(&["head"]),
            },
        )
        .unwrap();
        long.push(0);
        assert!(matches!(Job::decode(&long), Err(HandleError::Decode(_))));
    }
}
