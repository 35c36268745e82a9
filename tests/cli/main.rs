//! The `mefsim` command as a user runs it: what each command writes, the messages and exit
//! codes of bad input and failures, checkpoints, kill and resume.
//!
//! | module | what |
//! |---|---|
//! | `adaptive` | adaptive steps: long steps in the quiescent phase, fronts unchanged, bad adaptive input (exit 2) |
//! | `run` | the quick start's outputs, `check`, `config`, bad input (exit 2), Gmsh meshes, NaN (exit 3) |
//! | `mechanics` | mechanics runs and their failures, `reproduce`, fig2c sweep shards and merges, `bench` |
//! | `sweep` | a sweep over other keys than (D1, D2), the GNU parallel recipe, `--shard slurm`, bad sweep input (exit 2) |
//! | `fit` | the synthetic optical map fitted at CI size (recovery, coverage, shards, resume), a non-elliptic start, bad fit input (exit 2) |
//! | `full_disk` | a full disk under each table: whole lines, exit 1, a failed summary |
//! | `interop` | every VTU series read by VTK and by meshio, identically |
//! | `interrupt` | a run stopped on request: its checkpoint, status and bitwise resume |
//! | `tissue` | fibre sources agree, bad fibre input (exit 2), `ellipticity` on fibred tissue, the bundled scenarios with isotropic fibres and one region (bitwise) |
//! | `maps` | the maps' files and their consistency, probe traces, bad maps input (exit 2) |
//! | `regions` | bad region input (exit 2), a Gmsh physical surface as a scar |
//! | `resume` | SIGKILL and `--resume` bitwise, damaged checkpoints, thread counts, failure checkpoints |

#[path = "../common/mod.rs"]
mod common;

mod adaptive;
mod fit;
mod full_disk;
mod interop;
mod interrupt;
mod ionic;
mod maps;
mod mechanics;
mod regions;
mod resume;
mod run;
mod sweep;
mod tissue;
