//! The command line's commands that have a module of their own, beside main.rs (modules of the
//! binary, not of the library).

mod tasks;

pub use tasks::{downstream, task, DownstreamArgs, TaskCommand};
