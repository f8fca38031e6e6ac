//! The `attmc` binary: see `attmc --help`. Exit codes: 0 success, 2 bad input, 130 stopped by a
//! signal, 1 other failure.

fn main() {
    private_runtime_dir();
    attmc::cli::install_signal_handlers();
    std::process::exit(attmc::cli::main_with_args(std::env::args_os()));
}

/// Mesa's Vulkan drivers print "error: XDG_RUNTIME_DIR is invalid or not set in the
/// environment" wherever that directory is missing (containers, CI, ssh sessions), which reads
/// as a failure of a run that succeeds: a process without a usable one gets a private one,
/// `$TMPDIR/attmc-runtime-<uid>` (mode 700), before any Vulkan instance exists.
fn private_runtime_dir() {
    #[cfg(unix)]
    {
        use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
        let usable = std::env::var_os("XDG_RUNTIME_DIR")
            .map(std::path::PathBuf::from)
            .is_some_and(|d| d.is_absolute() && d.is_dir());
        if usable {
            return;
        }
        // Our uid: the owner of /proc/self (Linux; elsewhere the variable is left alone).
        let Ok(uid) = std::fs::metadata("/proc/self").map(|m| m.uid()) else { return };
        let dir = std::env::temp_dir().join(format!("attmc-runtime-{uid}"));
        let _ = std::fs::DirBuilder::new().mode(0o700).create(&dir);
        // A directory of ours, not a link another user planted to one.
        let ours = std::fs::symlink_metadata(&dir)
            .is_ok_and(|m| m.is_dir() && m.uid() == uid && m.permissions().mode() & 0o077 == 0);
        if ours {
            // SAFETY: the first thing `main` does, before any other thread exists.
            unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
        }
    }
}
