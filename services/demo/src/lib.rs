//! The demo's own view of the run ([`score`]), so that its `main` only sequences the lifecycle
//! steps; the processes are started and stopped by `wec_process::supervise`.

pub mod score;
