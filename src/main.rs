//! The `touchdown` command: parses arguments, runs [`touchdown::cli::run`], maps the result to
//! an exit status (0 ok, 1 some frames failed, 2 bad input).

use std::process::ExitCode;

fn main() -> ExitCode {
    match touchdown::cli::run(std::env::args_os()) {
        Ok(code) => code,
        Err(e) => {
            if touchdown::cli::is_broken_pipe(&e) {
                return ExitCode::SUCCESS;
            }
            eprintln!("touchdown: {e}");
            ExitCode::from(2)
        }
    }
}
