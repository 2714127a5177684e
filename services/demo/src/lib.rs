//! The demo's parts: the processes it starts ([`procs`]) and the live score it keeps
//! ([`score`]), so that its `main` only sequences them.

pub mod procs;
pub mod score;
