//! `mefsim`: the command line. It parses, calls the library and reports (src/cli/); all work is
//! done by the library.

mod cli;

use clap::Parser;

fn main() -> std::process::ExitCode {
    cli::dispatch(cli::Cli::parse())
}
