//! The `ulmd` binary: parse, run, report the error chain once.

use std::process::ExitCode;

fn main() -> ExitCode {
    ulmd::cli::main()
}
