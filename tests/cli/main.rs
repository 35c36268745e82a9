//! The `mefsim` command as a user runs it: what each command writes, the messages and exit
//! codes of bad input and failures, checkpoints, kill and resume.
//!
//! | module | what |
//! |---|---|
//! | `run` | the quick start's outputs, `check`, `config`, bad input (exit 2), Gmsh meshes, NaN (exit 3) |
//! | `mechanics` | mechanics runs and their failures, `reproduce`, `sweep`, `bench` |
//! | `resume` | SIGKILL and `--resume` bitwise, damaged checkpoints, thread counts, failure checkpoints |

#[path = "../common/mod.rs"]
mod common;

mod mechanics;
mod resume;
mod run;
