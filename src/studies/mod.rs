//! Studies: programs of many runs over the library, behind `mefsim reproduce`, `mefsim sweep`,
//! `mefsim fit` and `mefsim bench`.
//!
//! * [`reproduce`]: every figure of the paper from one command, as PNG + CSV + a Markdown report embedding them,
//!   and [`mef_competition`], the stretch-activated current against stress-assisted diffusion.
//! * [`sweep`]: a sweep of a scenario over any numeric keys (grid, list or space-filling
//!   design), resumable, shardable over job arrays and GNU parallel.
//! * [`fit`]: scenario parameters fitted to an observed activation map (grid, Nelder–Mead,
//!   linearised uncertainty).
//! * [`bench`]: throughput of the EP step, the mechanics Newton solve, and each stage of a
//!   coupled update against the EP step.
//!
//! [`StudyError`] is their failure: a run's [`SimError`], or the study's own inputs and
//! outputs.

pub mod bench;
pub mod cell;
pub mod fit;
pub mod mef_competition;
pub mod reproduce;
pub mod reproduce_all;
pub mod sweep;

use crate::io::config::Scenario;
use crate::sim::observers::progress::Progress;
use crate::sim::observers::CvSummary;
use crate::sim::scenario::{run_or_resume, RunOptions};
use crate::sim::{ErrorCategory, OutputError, SimError};
use std::path::PathBuf;

/// A line naming the run's folder `dir` on stderr, unless `progress` is hidden.
pub(crate) fn announce_run(dir: &std::path::Path, progress: Progress) {
    if progress != Progress::Hidden {
        eprintln!("mefsim: running {}", dir.display());
    }
}

/// Runs (or resumes) `s` into `dir`. Unless `progress` is hidden, a line naming the run's
/// folder comes first, then the run's own progress (a bar, or log lines in a batch job).
///
/// # Errors
/// The run's failure.
pub(crate) fn run_reported(
    s: &Scenario,
    dir: PathBuf,
    progress: Progress,
) -> Result<crate::sim::Summary, SimError> {
    announce_run(&dir, progress);
    run_or_resume(
        s,
        &RunOptions {
            out_dir: dir,
            progress,
            ..RunOptions::default()
        },
    )
}

/// Runs (or resumes) `s` into `dir`, reporting as `progress` says, and returns its conduction
/// velocities (empty where the run measured none).
///
/// # Errors
/// The run's failure.
pub(crate) fn conduction_velocity_of_run(
    s: &Scenario,
    dir: PathBuf,
    progress: Progress,
) -> Result<CvSummary, StudyError> {
    let summary = run_reported(s, dir, progress)?;
    Ok(summary
        .get::<CvSummary>("conduction_velocity")
        .cloned()
        .unwrap_or_default())
}

/// A pool of `jobs` worker threads (at least one) for a study's parallel runs.
///
/// # Errors
/// [`StudyError::Parameter`] (`--jobs`) if the threads cannot be started.
pub(crate) fn job_pool(jobs: usize) -> Result<rayon::ThreadPool, StudyError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .map_err(|e| StudyError::Parameter {
            what: "--jobs",
            message: e.to_string(),
        })
}

/// The failure of a study.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A run of the study failed, or its scenario is invalid.
    #[error(transparent)]
    Run(#[from] SimError),
    /// An input file of the study cannot be read.
    #[error("cannot read {}: {source}", path.display())]
    Unreadable {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// An input file of the study is malformed or does not fit.
    #[error("{}: {message}", path.display())]
    InputFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A parameter of the study is out of range.
    #[error("{what}: {message}")]
    Parameter {
        /// The flag or key.
        what: &'static str,
        /// What is wrong.
        message: String,
    },
    /// Writing an output failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The output folder's file system has too little free space for the study.
    #[error("{}: {message}", path.display())]
    DiskSpace {
        /// The output folder.
        path: PathBuf,
        /// How much is needed and free.
        message: String,
    },
    /// Reading back an output of the study failed (a picture for a figure panel).
    #[error("cannot read {}: {message}", path.display())]
    ReadBack {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
}

impl StudyError {
    /// The kind of failure.
    pub fn category(&self) -> ErrorCategory {
        match self {
            Self::Run(e) => e.category(),
            Self::Unreadable { .. } | Self::InputFile { .. } | Self::Parameter { .. } => {
                ErrorCategory::Input
            }
            Self::Output(_) | Self::ReadBack { .. } | Self::DiskSpace { .. } => {
                ErrorCategory::Output
            }
        }
    }

    /// Writing `path` failed with `source`.
    pub fn output(
        path: impl Into<PathBuf>,
        source: impl Into<Box<dyn std::error::Error + Send + Sync>>,
    ) -> Self {
        Self::Output(OutputError::new(path, source))
    }
}

impl From<crate::io::config::ConfigError> for StudyError {
    fn from(e: crate::io::config::ConfigError) -> Self {
        Self::Run(SimError::Config(e))
    }
}
