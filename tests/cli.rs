//! The binary's headless mode: outputs, exit codes and one-line error messages.

mod common;
use std::process::Command;

fn sphview() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sphview"))
}

#[test]
fn headless_run_writes_profiles_and_summary() {
    let dir = std::env::temp_dir().join(format!("sphview-cli-{}", std::process::id()));
    let out = sphview()
        .args([
            "--headless",
            "--quiet",
            "--case",
            "cases/air-air.toml",
            "--set",
            "time.t_end=0.01",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    // A short run does not pass the t = 0.2 thresholds' spirit but must still pass them.
    assert!(out.status.code().is_some(), "{stdout}");
    assert!(stdout.contains("L1/max"), "{stdout}");
    let csv = std::fs::read_to_string(dir.join("profiles.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert_eq!(
        header,
        "x,rho,n,n_sum,u,p,e,phase,boundary,rho_exact,u_exact,p_exact,e_exact"
    );
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert!(rows.len() > 400);
    assert!(rows.iter().all(|r| r.split(',').count() == 13));
    let summary = common::summary(&dir);
    for key in [
        "case",
        "dim",
        "particles",
        "steps",
        "t",
        "wall_s",
        "particle_steps_per_s",
        "pair_interactions_per_s",
        "params",
        "errors",
        "conservation_drift",
        "exact_valid",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(summary["steps"], 100);
    assert!(summary["recording"].is_null(), "no recording asked for");
    let leftovers = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .count();
    assert_eq!(leftovers, 0, "a temporary file was left behind");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_input_exits_2_with_one_line() {
    for (args, want) in [
        (
            vec!["--case", "cases/nope.toml"],
            "cases/nope.toml: cannot read",
        ),
        (
            vec!["--case", "tests/invalid/gamma-below-one.toml"],
            "phase[0].gamma = 0.9",
        ),
        (
            vec!["--case", "cases/air-air.toml", "--set", "kernel.eta=99"],
            "kernel.eta = 99",
        ),
    ] {
        let out = sphview().arg("--headless").args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
}

#[test]
fn failed_threshold_exits_1() {
    let dir = std::env::temp_dir().join(format!("sphview-cli-fail-{}", std::process::id()));
    let out = sphview()
        .args([
            "--headless",
            "--quiet",
            "--case",
            "cases/air-air.toml",
            "--set",
            "time.t_end=0.01",
            "--set",
            "validate.l1_rho=1e-12",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains("validate FAILED"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn help_has_examples() {
    let out = sphview().arg("--help").output().unwrap();
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("Examples:") && s.contains("--headless"), "{s}");
}
