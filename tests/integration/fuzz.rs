//! The scenario loader against tests/fuzz/scenarios (300 mutated presets, tests/fuzz/README.md):
//! every file is accepted or rejected exactly as tests/fuzz/expected.txt says, a rejection
//! names the field or says the file is malformed, and nothing panics or aborts.

use crate::campaign_tool::attmc_binary;
use std::path::Path;

/// Whether a rejection's message names a field (a backquoted path) or says the TOML or its
/// UTF-8 text is malformed: the rule of tests/fuzz/README.md.
fn names_the_problem(stderr: &str) -> bool {
    let backquoted =
        stderr.split('`').skip(1).step_by(2).any(|s| {
            s.chars().next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_') && !s.contains('\n')
        });
    backquoted || stderr.contains("TOML") || stderr.contains("valid UTF-8")
}

#[test]
fn every_mutated_scenario_is_accepted_or_rejected_by_name_never_a_panic() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let bin = attmc_binary();
    let expected = std::fs::read_to_string(root.join("expected.txt")).unwrap();
    let mut checked = 0;
    let mut wrong = Vec::new();
    for line in expected.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()) {
        let (file, code) = line.rsplit_once(' ').unwrap();
        let want: i32 = code.parse().unwrap();
        let out = std::process::Command::new(&bin)
            .args(["scenario", "check"])
            .arg(root.join("scenarios").join(file))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        match out.status.code() {
            Some(c) if c == want && (c == 0 || names_the_problem(&stderr)) => {}
            other => wrong.push(format!("{file}: exit {other:?}, expected {want}: {}", stderr.trim())),
        }
        checked += 1;
    }
    let on_disk = std::fs::read_dir(root.join("scenarios")).unwrap().count();
    assert_eq!(checked, on_disk, "expected.txt lists every file of the corpus");
    assert!(checked >= 300, "the corpus is there ({checked} files)");
    assert!(wrong.is_empty(), "{} of {checked} files:\n{}", wrong.len(), wrong.join("\n"));
}
