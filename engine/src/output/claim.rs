//! Who may write into an output directory. A campaign writes into a new or empty directory, or
//! into one attmc wrote for the same campaign; a directory holding an earlier attmc result is
//! replaced only with `--force` (and then only the files that result listed, so nothing stale
//! is left beside the new one); a directory holding anything else, and `/`, are never written
//! into. A lock file keeps two writers out of one directory.

use std::path::{Path, PathBuf};

/// The lock file of a directory being written.
pub const LOCK_FILE: &str = ".attmc-lock";

/// Files attmc writes outside a manifest's list: traces, replays, and what a kill while the
/// checkpoint was being removed leaves of it.
const ALSO_OURS: [&str; 3] = ["timeseries.csv", "replay", crate::campaign::PARTIAL_DIR];

/// What an output directory holds.
#[derive(Debug, PartialEq)]
pub enum Holds {
    /// Nothing (or it does not exist yet).
    Nothing,
    /// The finished result of an attmc command (`manifest.json`): its kind and files.
    Result {
        /// `run`, `sweep` or `merge`.
        kind: String,
        /// The files it wrote, relative to the directory.
        files: Vec<String>,
    },
    /// Something attmc did not write (the first such entry).
    Foreign(PathBuf),
}

/// What `dir` holds (a lock and write probes left by a killed attmc do not count).
pub fn holds(dir: &Path) -> Result<Holds, String> {
    let read = match std::fs::read_dir(dir) {
        Ok(r) => r,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Holds::Nothing),
        Err(e) => return Err(format!("{}: {e}", dir.display())),
    };
    let mut entries = Vec::new();
    for e in read {
        let name = e.map_err(|e| format!("{}: {e}", dir.display()))?.file_name();
        let name = name.to_string_lossy().into_owned();
        if name != LOCK_FILE && !name.starts_with(".attmc-write-test.") && stale_writer(&name).is_none() {
            entries.push(name);
        }
    }
    if entries.is_empty() {
        return Ok(Holds::Nothing);
    }
    let manifest = dir.join("manifest.json");
    let listed = std::fs::read_to_string(&manifest).ok().and_then(|t| {
        let v: serde_json::Value = serde_json::from_str(&t).ok()?;
        let kind = v.get("kind")?.as_str()?.to_string();
        v.get("tool_version")?;
        let files: Vec<String> =
            v.get("files")?.as_array()?.iter().filter_map(|f| f.as_str().map(String::from)).collect();
        Some((kind, files))
    });
    let Some((kind, files)) = listed else {
        entries.sort();
        return Ok(Holds::Foreign(dir.join(&entries[0])));
    };
    // Every entry must be the result's: a listed file, the first component of one (plots/), a
    // trace or a replay.
    let ours = |name: &str| {
        name == "manifest.json"
            || ALSO_OURS.contains(&name)
            || files.iter().any(|f| f == name || f.split('/').next() == Some(name))
    };
    entries.sort();
    if let Some(other) = entries.iter().find(|n| !ours(n)) {
        return Ok(Holds::Foreign(dir.join(other)));
    }
    Ok(Holds::Result { kind, files })
}

/// Remove what an earlier result in `dir` wrote: the files it listed, its traces and replays,
/// and the folders they leave empty. Paths that leave the directory are ignored.
pub fn remove_result(dir: &Path, files: &[String]) -> Result<(), String> {
    let safe =
        |f: &str| !f.is_empty() && !f.starts_with('/') && !f.split('/').any(|c| c == ".." || c.is_empty());
    let mut folders = Vec::new();
    let listed = files.iter().map(String::as_str).chain(["manifest.json", "timeseries.csv"]);
    for f in listed.filter(|f| safe(f)) {
        let p = dir.join(f);
        if p.is_file() {
            std::fs::remove_file(&p).map_err(|e| format!("{}: {e}", p.display()))?;
        }
        if let Some((first, _)) = f.split_once('/') {
            folders.push(dir.join(first));
        }
    }
    for sub in ["replay", crate::campaign::PARTIAL_DIR] {
        let p = dir.join(sub);
        if p.is_dir() {
            std::fs::remove_dir_all(&p).map_err(|e| format!("{}: {e}", p.display()))?;
        }
    }
    for d in folders {
        // Only when empty: anything else in it stays.
        let _ = std::fs::remove_dir(d);
    }
    Ok(())
}

/// A held lock on an output directory, released when dropped.
#[derive(Debug)]
pub struct DirLock {
    path: PathBuf,
}

impl Drop for DirLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// The files of a result directory's top level that attmc writes through a temporary name.
const WRITTEN: [&str; 11] = [
    "stats.csv",
    "runs.csv",
    "timeseries.csv",
    "points.csv",
    "stats.parquet",
    "runs.parquet",
    "timeseries.parquet",
    "points.parquet",
    "campaign.json",
    "report.html",
    "manifest.json",
];

/// The pid of a dead attmc that left `name` half-written: one of its files being written
/// (`.stats.csv.tmp.PID`, `AtomicFile`) or a sweep's rows (`.sweep-stats.csv.PID.N`,
/// `.sweep-runs.csv.PID.N`), whose writer is gone. Any other name is not attmc's.
fn stale_writer(name: &str) -> Option<u32> {
    let pid = if let Some(rest) =
        name.strip_prefix(".sweep-stats.csv.").or(name.strip_prefix(".sweep-runs.csv."))
    {
        rest.split('.').next()?.parse().ok()?
    } else {
        let (file, pid) = name.strip_prefix('.')?.rsplit_once(".tmp.")?;
        if !WRITTEN.contains(&file) {
            return None;
        }
        pid.parse().ok()?
    };
    (!alive(pid)).then_some(pid)
}

/// Whether process `pid` is alive (Linux's /proc; elsewhere a lock is taken as live).
fn alive(pid: u32) -> bool {
    if !Path::new("/proc/self").exists() {
        return true;
    }
    Path::new(&format!("/proc/{pid}")).exists()
}

/// Take `dir`'s lock (the directory must exist): refused while another live attmc holds it; a
/// lock left by a killed process is taken over.
pub fn lock(dir: &Path) -> Result<DirLock, String> {
    let path = dir.join(LOCK_FILE);
    let me = std::process::id();
    for _ in 0..2 {
        match std::fs::OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(mut f) => {
                use std::io::Write;
                write!(f, "{me}").map_err(|e| format!("{}: {e}", path.display()))?;
                // What killed writers left half-written goes, now that the directory is ours.
                for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
                    if stale_writer(&e.file_name().to_string_lossy()).is_some() {
                        let _ = std::fs::remove_file(e.path());
                    }
                }
                return Ok(DirLock { path });
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let holder = std::fs::read_to_string(&path).ok().and_then(|t| t.trim().parse::<u32>().ok());
                match holder {
                    Some(pid) if pid != me && alive(pid) => {
                        return Err(format!(
                            "{}: another attmc (pid {pid}) is writing into this directory ({LOCK_FILE})",
                            dir.display()
                        ));
                    }
                    _ => {
                        let _ = std::fs::remove_file(&path);
                    }
                }
            }
            Err(e) => return Err(format!("{}: {e}", path.display())),
        }
    }
    Err(format!("{}: could not take the lock", path.display()))
}

/// Whether `dir` is the file system's root (after links).
pub fn is_root(dir: &Path) -> bool {
    let d = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    d.parent().is_none()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_result_its_stale_files_and_foreign_files_are_told_apart() {
        let t = tempfile::tempdir().unwrap();
        let d = t.path();
        assert_eq!(holds(&d.join("new")).unwrap(), Holds::Nothing);
        assert_eq!(holds(d).unwrap(), Holds::Nothing);
        std::fs::write(d.join(LOCK_FILE), "1").unwrap();
        assert_eq!(holds(d).unwrap(), Holds::Nothing, "a stale lock alone");
        std::fs::create_dir(d.join("plots")).unwrap();
        for f in ["stats.csv", "timeseries.csv", "plots/a.svg"] {
            std::fs::write(d.join(f), "x").unwrap();
        }
        std::fs::create_dir(d.join("replay")).unwrap();
        std::fs::write(d.join("replay/run-1.csv"), "x").unwrap();
        assert!(matches!(holds(d).unwrap(), Holds::Foreign(_)), "no manifest: not ours");
        let m =
            r#"{"kind":"run","tool_version":"0.1.0","files":["stats.csv","plots/a.svg","manifest.json"]}"#;
        std::fs::write(d.join("manifest.json"), m).unwrap();
        let files = match holds(d).unwrap() {
            Holds::Result { kind, files } => {
                assert_eq!(kind, "run");
                files
            }
            other => panic!("{other:?}"),
        };
        std::fs::write(d.join("mine.txt"), "keep").unwrap();
        assert_eq!(holds(d).unwrap(), Holds::Foreign(d.join("mine.txt")));
        remove_result(d, &files).unwrap();
        let mut left: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(left, [LOCK_FILE, "mine.txt"], "only the result's files went");
    }

    #[test]
    fn files_a_killed_writer_left_half_written_do_not_count_and_go_with_the_lock() {
        let t = tempfile::tempdir().unwrap();
        let d = t.path();
        let dead = u32::MAX - 1;
        for f in [format!(".stats.csv.tmp.{dead}"), format!(".sweep-runs.csv.{dead}.0")] {
            std::fs::write(d.join(f), "half").unwrap();
        }
        assert_eq!(holds(d).unwrap(), Holds::Nothing);
        let live = d.join(format!(".runs.csv.tmp.{}", std::process::id()));
        std::fs::write(&live, "being written").unwrap();
        assert_eq!(holds(d).unwrap(), Holds::Foreign(live.clone()), "a live writer's file counts");
        std::fs::remove_file(&live).unwrap();
        let users = d.join(format!(".notes.tmp.{dead}"));
        std::fs::write(&users, "mine").unwrap();
        assert_eq!(holds(d).unwrap(), Holds::Foreign(users.clone()), "not a name attmc writes");
        std::fs::remove_file(&users).unwrap();
        let l = lock(d).unwrap();
        let left: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(left, [LOCK_FILE]);
        drop(l);
    }

    #[test]
    fn a_live_lock_is_refused_and_a_dead_one_taken_over() {
        let t = tempfile::tempdir().unwrap();
        let l = lock(t.path()).unwrap();
        // Our own lock again: a second writer in this process is the same writer.
        drop(l);
        assert!(!t.path().join(LOCK_FILE).exists(), "released on drop");
        // pid 1 is always alive.
        std::fs::write(t.path().join(LOCK_FILE), "1").unwrap();
        assert!(lock(t.path()).unwrap_err().contains("pid 1"));
        // A pid above the kernel's maximum (4194304) is never alive.
        std::fs::write(t.path().join(LOCK_FILE), "4294967295").unwrap();
        let l = lock(t.path()).unwrap();
        assert_eq!(
            std::fs::read_to_string(t.path().join(LOCK_FILE)).unwrap(),
            std::process::id().to_string()
        );
        drop(l);
        assert!(is_root(Path::new("/")));
        assert!(!is_root(t.path()));
    }
}
