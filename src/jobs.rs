//! Every kind of work item a worker evaluates: the registry behind the
//! envelope of [`crate::work`] (`{"<KIND>": item}` on the wire).
//!
//! A new kind is an [`Item`] in its capability's module plus one variant
//! here, named by its [`Item::KIND`].

use crate::armax::ArmaxJob;
use crate::fit::{GridJob, LmJob, PolishJob};
use crate::targets::TargetView;
use crate::work::{BoxError, Item, Tagged};
use serde::{Deserialize, Serialize};

/// Any work item, as it travels.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Job {
    /// [`GridJob`].
    Grid(GridJob),
    /// [`PolishJob`].
    Polish(PolishJob),
    /// [`ArmaxJob`].
    Armax(ArmaxJob),
    /// [`LmJob`].
    Lm(LmJob),
}

/// Why a worker could not answer an item.
#[derive(Debug, thiserror::Error)]
pub enum HandleError {
    /// The bytes are not a job of a known kind.
    #[error("undecodable job")]
    Decode(#[source] serde_json::Error),
    /// The item failed (its own error).
    #[error(transparent)]
    Item(BoxError),
    /// The output could not be encoded.
    #[error("cannot encode the result")]
    Encode(#[source] serde_json::Error),
}

fn answer<I: Item>(item: &I, view: &TargetView) -> Result<Vec<u8>, HandleError> {
    let output = item
        .evaluate(view)
        .map_err(|e| HandleError::Item(Box::new(e)))?;
    serde_json::to_vec(&Tagged(I::KIND, &output)).map_err(HandleError::Encode)
}

/// Decodes a job, evaluates it and encodes its output: the whole of a
/// worker's science.
pub fn handle(job: &[u8], view: &TargetView) -> Result<Vec<u8>, HandleError> {
    match serde_json::from_slice(job).map_err(HandleError::Decode)? {
        Job::Grid(item) => answer(&item, view),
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
            points: vec![vec![1.0]],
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
            serde_json::from_slice(&serde_json::to_vec(&Tagged(I::KIND, item)).unwrap()).unwrap()
        }
        assert_eq!(wire(&grid), Job::Grid(grid));
        assert_eq!(wire(&polish), Job::Polish(polish));
        assert_eq!(wire(&armax), Job::Armax(armax));
    }
}
