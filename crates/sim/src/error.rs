use std::path::PathBuf;

/// Everything that can go wrong in this crate. Scene errors name the file and the key; run errors name the step.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("{file}: cannot read: {error}")]
    Read {
        file: PathBuf,
        error: std::io::Error,
    },
    #[error("{file}: {message}")]
    Parse { file: PathBuf, message: String },
    #[error("{file}: {key}: {message}")]
    Invalid {
        file: PathBuf,
        key: String,
        message: String,
    },
    #[error("--set {assignment}: {message}")]
    Override { assignment: String, message: String },
    #[error("{file}: {0}", file = .1.display())]
    Geometry(plugflow_core::GeometryError, PathBuf),
    #[error(
        "the run became unstable at step {step}: {cause}. This usually means the time step is too large for the \
         forces in the scene; reduce run.dt"
    )]
    Unstable { step: u64, cause: String },
    #[error("{file}: {0}", file = .1.display())]
    Packing(crate::packing::PackingError, PathBuf),
    #[error("the checkpoint does not fit this scene: {message}")]
    Checkpoint { message: String },
    #[error("observer failed at step {step}: {message}")]
    Observer { step: u64, message: String },
    /// The observer asked the loop to stop (a signal): not a failure of the run, which can be continued.
    #[error("stopped at step {step} by {reason}")]
    Stopped { step: u64, reason: String },
}
