//! The error of a run: a setting that cannot be used, or a file that cannot be written. Apart
//! from [`crate::sim`] so that the modules a run drives (the recorder, the MCAP log, the
//! margin series) return it without depending on the run.

/// A run setting that cannot be used, naming the flag.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("{0}")]
    Theta(#[from] crate::world::ThetaError),
    #[error("{flag}: {reason}")]
    Setting { flag: &'static str, reason: String },
    #[error("{path}: {source}")]
    Output {
        path: String,
        source: std::io::Error,
    },
    /// A run log (trajectory.csv, metrics.csv, edges.csv) could not be written; the error
    /// names the file and what it kept (`recorder`).
    #[error("{0}")]
    Log(std::io::Error),
}
