//! The `attmc` binary: see `attmc --help`. Exit codes: 0 success, 2 bad input, 1 other failure.

fn main() {
    std::process::exit(attmc::cli::main_with_args(std::env::args_os()));
}
