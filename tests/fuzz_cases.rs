//! A mutation fuzzer for the case parser: shipped case files with bytes flipped, tokens and
//! lines swapped, numbers replaced by NaN, infinities, negatives and huge values. Every
//! mutant must load to a case or a one-line error; a case that loads must lay out its lattice,
//! and a small one must take a few steps, without a panic. It runs 2 s in the test suite;
//! `SPHVIEW_FUZZ_SECONDS=600 cargo test --release --test fuzz_cases -- --nocapture` is the
//! ten-minute run.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::{Duration, Instant};

use sphview::case::Case;
use sphview::sph::AnySimulation;

mod common;
use common::Rng;

const NUMBERS: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "0.0",
    "1e308",
    "-1e308",
    "1e-320",
    "2",
    "3",
    "1000000",
    "99999999999",
    "-0.0",
    "0.5",
    "\"x\"",
    "[]",
    "[1.0]",
    "[1.0, 2.0]",
    "{}",
    "true",
];
const TOKENS: &[&str] = &[
    "[[region]]",
    "[[phase]]",
    "[scheme]",
    "[time]",
    "dim = 2",
    "dim = 1",
    "box = { min = [0.0], max = [1.0] }",
    "per_unit_length = 3",
    "cfl = 0.3",
    "dt = 1e-4",
    "kind = \"exact\"",
    "=",
    "\"",
    "[",
    "]",
    "{",
    "}",
    "\n",
    "#",
    "phase = \"air\"",
    "name = \"\"",
    "gamma = 1.0000001",
    "p_ref = 1e20",
];

fn mutate(src: &str, rng: &mut Rng) -> String {
    let mut s = src.to_string();
    for _ in 0..1 + rng.below(4) {
        match rng.below(5) {
            0 if !s.is_empty() => {
                let mut b = s.into_bytes();
                let i = rng.below(b.len());
                b[i] = (rng.next() & 0x7f) as u8;
                s = String::from_utf8_lossy(&b).into_owned();
            }
            1 => {
                // Replace a number with a hostile value.
                let nums: Vec<(usize, usize)> = s
                    .char_indices()
                    .filter(|(_, c)| c.is_ascii_digit())
                    .map(|(i, _)| (i, i + 1))
                    .collect();
                if let Some(&(a, b)) = nums.get(rng.below(nums.len())) {
                    let mut e = b;
                    while e < s.len()
                        && (s.as_bytes()[e].is_ascii_digit() || b".eE-".contains(&s.as_bytes()[e]))
                    {
                        e += 1;
                    }
                    s.replace_range(a..e, NUMBERS[rng.below(NUMBERS.len())]);
                }
            }
            2 => {
                let lines: Vec<&str> = s.lines().collect();
                let i = rng.below(lines.len());
                let tok = TOKENS[rng.below(TOKENS.len())];
                let mut v: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
                v.insert(i, tok.to_string());
                s = v.join("\n");
            }
            3 => {
                let mut v: Vec<String> = s.lines().map(|l| l.to_string()).collect();
                if !v.is_empty() {
                    let i = rng.below(v.len());
                    v.remove(i);
                }
                s = v.join("\n");
            }
            _ => {
                let mut v: Vec<String> = s.lines().map(|l| l.to_string()).collect();
                if v.len() > 1 {
                    let (i, j) = (rng.below(v.len()), rng.below(v.len()));
                    v.swap(i, j);
                }
                s = v.join("\n");
            }
        }
    }
    s
}

fn exercise(text: &str) {
    let Ok(case) = Case::from_toml(text, "fuzz.toml", &[]) else {
        return;
    };
    if case.particle_estimate() > 20_000.0 {
        let _ = sphview::validation::exact_reference(&case);
        return;
    }
    let _ = sphview::validation::exact_reference(&case);
    let _ = sphview::sedov::compare::reference(&case);
    if let Ok(mut sim) = AnySimulation::new(&case) {
        for _ in 0..3 {
            if sim.step().is_err() {
                break;
            }
        }
        let _ = sim.snapshot();
    }
}

#[test]
fn mutated_cases_never_panic() {
    let seconds: u64 = std::env::var("SPHVIEW_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2);
    let mut seeds = Vec::new();
    for dir in ["cases", "cases/hard", "tests/invalid"] {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            if e.path().extension().is_some_and(|x| x == "toml") {
                seeds.push(std::fs::read_to_string(e.path()).unwrap());
            }
        }
    }
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let end = Instant::now() + Duration::from_secs(seconds);
    let (mut runs, mut accepted) = (0u64, 0u64);
    while Instant::now() < end {
        let text = mutate(&seeds[rng.below(seeds.len())], &mut rng);
        let ok = catch_unwind(AssertUnwindSafe(|| exercise(&text)));
        assert!(ok.is_ok(), "panic on this case file:\n{text}");
        if Case::from_toml(&text, "fuzz.toml", &[]).is_ok() {
            accepted += 1;
        }
        runs += 1;
    }
    eprintln!("fuzz: {runs} mutants in {seconds} s, {accepted} accepted as valid cases, no panic");
    assert!(runs > 100);
}
