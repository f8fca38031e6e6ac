//! The `attmc` binary: see `attmc --help`. Exit codes: 0 success, 2 bad input, 130 stopped by a
//! signal, 1 other failure.

fn main() {
    attmc::cli::install_signal_handlers();
    std::process::exit(attmc::cli::main_with_args(std::env::args_os()));
}
