//! The `fitcoupling` command-line program: a thin layer over the library.

mod cli;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    cli::quiet_broken_pipe();
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("fitcoupling: error: {}", cli::error_message(&err));
            ExitCode::from(2)
        }
    }
}
