//! `mocapdb`: the command-line tool of the mocapdb motion-capture database.

#![forbid(unsafe_code)]

mod cli;
mod commands;

use clap::Parser;
use std::process::ExitCode;

/// Exit status of a Unix tool whose reader went away (128 + SIGPIPE), as `mocapdb ... | head`
/// would see from `cat`.
const BROKEN_PIPE_EXIT: i32 = 141;

fn main() -> ExitCode {
    quiet_on_broken_pipe();
    let args = cli::Cli::parse();
    match commands::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(commands::CliError::Exit(code)) => ExitCode::from(code),
        Err(e @ commands::CliError::Engine(mocapdb::Error::Cancelled)) => {
            eprintln!("{e}");
            ExitCode::from(commands::INTERRUPTED_EXIT)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Rust ignores SIGPIPE, so a closed stdout (`mocapdb query DB ... | head`) makes the next
/// `println!` panic with a backtrace. Exit quietly instead, like a Unix tool killed by the
/// signal. Only a query's printing stops: what was committed stays committed, and nothing a
/// read-only command does needs its destructors.
fn quiet_on_broken_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if message.starts_with("failed printing to stdout") && message.contains("Broken pipe") {
            std::process::exit(BROKEN_PIPE_EXIT);
        }
        default(info);
    }));
}
