//! Sweeps that outgrow one machine: a jobs file (one headless command a line, for GNU
//! `parallel`) and a Slurm job-array script over it. Every path in them is absolute, so they
//! run from any directory (and, on a shared file system, on any machine).

use std::path::Path;

use super::plan::Point;

/// `s` quoted for a POSIX shell (left alone when it is plainly safe).
pub fn shell_quote(s: &str) -> String {
    let safe = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c));
    if safe {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// The headless command of one run: its output goes to `runs_dir/<id>`; a small run is held
/// to one thread (a large one takes every core of its machine).
pub fn command(exe: &Path, case_file: &Path, runs_dir: &Path, p: &Point, small: bool) -> String {
    let mut args: Vec<String> = vec![
        exe.display().to_string(),
        "--headless".into(),
        "--quiet".into(),
    ];
    if small {
        args.extend(["--threads".into(), "1".into()]);
    }
    args.extend(["--case".into(), case_file.display().to_string()]);
    for o in &p.overrides {
        args.extend(["--set".into(), o.clone()]);
    }
    args.extend(["--out".into(), runs_dir.join(&p.id).display().to_string()]);
    args.iter()
        .map(|a| shell_quote(a))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The Slurm job-array script: task k runs line k of `jobs`. Exit codes 1 (a `[validate]`
/// threshold failed) and 3 (a blow-up) are outcomes the sweep records, not failed tasks.
pub fn slurm_script(jobs: &Path, lines: usize, out_dir: &Path, exe: &Path) -> String {
    let jobs = shell_quote(&jobs.display().to_string());
    let logs = out_dir.join("slurm");
    let dir = shell_quote(&out_dir.display().to_string());
    format!(
        "#!/bin/bash
# Written by `sphview sweep --emit-slurm`: one array task per line of {jobs}.
#   sbatch THIS_FILE
# and once every task is done:
#   {exe} sweep --collect {dir}
#SBATCH --job-name=sphview-sweep
#SBATCH --array=1-{lines}
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --output={logs}/%A_%a.out
set -u
line=$(sed -n \"${{SLURM_ARRAY_TASK_ID}}p\" {jobs})
[ -n \"$line\" ] || {{ echo \"no line $SLURM_ARRAY_TASK_ID in {jobs}\" >&2; exit 2; }}
status=0
eval \"$line\" || status=$?
case $status in
  0|1|3) exit 0 ;;
  *) exit $status ;;
esac
",
        exe = shell_quote(&exe.display().to_string()),
        logs = logs.display(),
    )
}
