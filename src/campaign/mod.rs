//! Campaigns: many (dataset, analysis) items run unattended, resumable.
//!
//! A campaign is a [`plan`] (TOML) listing datasets, models, effect sets and
//! analyses with their options; it expands to [`plan::Item`]s, each of which
//! writes its own report. Each item has an identity — a hash of its analysis,
//! options and dataset content ([`hash`]) — and the [`journal`] records
//! which identities finished, so a rerun skips those and redoes the rest.
//! The [`summary`] gathers the items' reports into one table. A run's
//! [`items`] (shard, identities, command lines, what is done), the
//! [`status`] table and the [`slurm`] scripts are here too.
//!
//! ("Campaign" here is this batch of items; a dataset is one measurement
//! set.) Running items — processes, locks, terminals — is the
//! coordinator's part.

pub mod hash;
pub mod items;
pub mod journal;
pub mod plan;
pub mod slurm;
pub mod status;
pub mod summary;

pub use journal::{Entry, Journal, Status};
pub use plan::{Analysis, DatasetRef, Item, Plan, PlanError};
pub use summary::Summary;
