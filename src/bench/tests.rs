use super::*;

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "sphview-bench-{tag}-{}-{}",
        std::process::id(),
        headless::timestamp()
    ));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn speed_run_example(case: &str, r: i64, l1: [Option<f64>; 3]) -> SpeedRun {
    SpeedRun {
        case: case.to_string(),
        per_unit_length: r,
        particles: r as usize + 20,
        steps: 2000,
        dt: Some(1e-4),
        status: "finished".to_string(),
        wall_s: 0.001 * r as f64,
        cpu_s: if r == 200 {
            None
        } else {
            Some(0.002 * r as f64)
        },
        particle_steps_per_s: 1.5e7,
        pair_interactions_per_s: 2.5e8,
        threads: 2,
        preset: "study",
        skip_quiet: true,
        active_mean: 0.5,
        l1_kind: l1[0].map(|_| "absolute"),
        l1,
        order: [Some(0.9), None, Some(1.1)],
    }
}

/// Splits CSV text into rows of fields (the writer quotes nothing in these tables).
fn parse_csv(text: &str) -> Vec<Vec<String>> {
    text.lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn csv_has_a_header_and_one_parseable_row_per_run() {
    let runs = [
        speed_run_example("air-air", 100, [Some(1e-2), Some(2e-2), Some(3e-2)]),
        speed_run_example("air-air", 200, [Some(5e-3), Some(1e-2), Some(1.5e-2)]),
        speed_run_example("chamber-air-air", 25, [None, None, None]),
    ];
    let mut t = speed_table();
    for r in &runs {
        t.push(speed_row(r));
    }
    let rows = parse_csv(&t.csv());
    assert_eq!(rows.len(), 1 + runs.len(), "header + one row per run");
    let header = &rows[0];
    assert_eq!(header.len(), t.columns.len());
    for col in [
        "case",
        "per_unit_length",
        "wall_s",
        "cpu_s",
        "l1_rho",
        "order_rho",
        "l1_kind",
    ] {
        assert!(
            header.iter().any(|h| h == col),
            "missing column {col}: {header:?}"
        );
    }
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for (row, run) in rows[1..].iter().zip(&runs) {
        assert_eq!(row.len(), header.len(), "row {row:?}");
        assert_eq!(row[col("case")], run.case);
        assert_eq!(
            row[col("per_unit_length")].parse::<i64>().unwrap(),
            run.per_unit_length
        );
        let wall: f64 = row[col("wall_s")].parse().unwrap();
        assert_eq!(wall, run.wall_s, "full precision in the CSV");
        match run.l1[0] {
            Some(v) => assert_eq!(row[col("l1_rho")].parse::<f64>().unwrap(), v),
            None => assert_eq!(row[col("l1_rho")], "", "missing values are empty fields"),
        }
        match run.cpu_s {
            Some(v) => assert_eq!(row[col("cpu_s")].parse::<f64>().unwrap(), v),
            None => assert_eq!(row[col("cpu_s")], ""),
        }
    }

    // The other two tables too.
    let mut th = threads_table();
    for k in [1, 2] {
        th.push(thread_row(&ThreadRow {
            threads: k,
            particles: 90_000,
            steps: 20,
            walls_s: vec![1.0 / k as f64, 1.1 / k as f64],
            best_wall_s: 1.0 / k as f64,
            cpu_s: Some(1.0),
            pairs: 1_000_000,
            speedup: k as f64,
            identical: true,
        }));
    }
    let rows = parse_csv(&th.csv());
    assert_eq!(rows.len(), 3);
    assert!(rows.iter().all(|r| r.len() == th.columns.len()), "{rows:?}");

    let mut sz = sizes_table();
    let size_rows: Vec<SizeRow> = SIZES
        .iter()
        .map(|&(target, r)| SizeRow {
            target,
            per_unit_length: r,
            particles: (6 * r * 6 * r) as usize,
            runs: 1,
            steps: 10,
            setup_s: 0.1,
            wall_s: 1e-6 * target,
            cpu_s: None,
            threads: 2,
            pairs: 40 * 10 * (6 * r * 6 * r) as u64,
        })
        .collect();
    for r in &size_rows {
        sz.push(size_row(r));
    }
    let rows = parse_csv(&sz.csv());
    assert_eq!(rows.len(), 1 + SIZES.len());
    assert!(rows.iter().all(|r| r.len() == sz.columns.len()));
    let (ratio, _, _) = cost_ratio(&size_rows).unwrap();
    assert!(ratio >= 1.0);

    // The Markdown table has a header, a rule and one line per row.
    let md = t.markdown();
    assert_eq!(md.lines().count(), 2 + runs.len());
    assert!(md.contains("n/a"));
}

#[test]
fn fixed_steps_shrink_above_the_case_resolution_only() {
    let base = Case::load(Path::new("cases/air-air.toml"), &[]).unwrap();
    assert_eq!(base.resolution.per_unit_length, 400);
    assert_eq!(base.time.dt, Some(1e-4));
    assert_eq!(ladder_dt(&base, 100), None);
    assert_eq!(ladder_dt(&base, 400), None);
    assert_eq!(ladder_dt(&base, 1600), Some(2.5e-5));
    let chamber = Case::load(Path::new("cases/chamber-air-air.toml"), &[]).unwrap();
    assert_eq!(
        ladder_dt(&chamber, 100),
        None,
        "a CFL case keeps its Courant number"
    );
    // The plan applies it.
    let args = BenchArgs {
        ladder: Ladder::AirAir,
        ..BenchArgs::default()
    };
    let plan = plan(&args).unwrap();
    let dts: Vec<(i64, Option<f64>)> = plan.ladders[0]
        .iter()
        .map(|(r, c)| (*r, c.time.dt))
        .collect();
    assert_eq!(
        dts,
        [
            (100, Some(1e-4)),
            (200, Some(1e-4)),
            (400, Some(1e-4)),
            (800, Some(5e-5)),
            (1600, Some(2.5e-5)),
            (3200, Some(1.25e-5)),
        ]
    );
}

#[test]
fn table_flags_select_what_runs() {
    let all = plan(&BenchArgs::default()).unwrap();
    // Each ladder with skipping on, then off.
    assert_eq!(all.ladders.len(), 6);
    assert_eq!(
        all.ladders.iter().map(Vec::len).collect::<Vec<_>>(),
        [6, 6, 6, 6, 3, 3]
    );
    let skips: Vec<bool> = all
        .ladders
        .iter()
        .map(|l| l[0].1.scheme.skip_quiet)
        .collect();
    assert_eq!(skips, [true, false, true, false, true, false]);
    assert!(all.threads.is_some());
    assert_eq!(all.sizes.len(), SIZES.len());
    assert_eq!(
        all.runs() as usize,
        30 + THREAD_COUNTS.len() * THREADS_REPEATS + SIZES.len()
    );

    let threads = plan(&BenchArgs {
        threads_scaling: true,
        ..BenchArgs::default()
    })
    .unwrap();
    assert!(threads.ladders.is_empty() && threads.sizes.is_empty());
    assert_eq!(threads.threads.as_ref().map(|t| t.1), Some(THREADS_STEPS));

    // Each rung of the air-air ladder with the file's scheme, then the robust preset; the
    // preset replaces the file's coefficients (its alpha_e 0.5) and keeps the rung's dt.
    let both = plan(&BenchArgs {
        speed_vs_error: true,
        ladder: Ladder::AirAir,
        skip_quiet: Skip::On,
        preset: Schemes::Both,
        ..BenchArgs::default()
    })
    .unwrap();
    assert_eq!(both.ladders.len(), 2);
    let (file, robust) = (&both.ladders[0], &both.ladders[1]);
    assert_eq!(file[0].1.scheme.preset, crate::sph::params::Preset::Study);
    assert_eq!(file[0].1.scheme.alpha_e, 0.5);
    assert_eq!(
        robust[0].1.scheme,
        crate::sph::params::Preset::Robust.params()
    );
    for ((r_f, f), (r_r, r)) in file.iter().zip(robust) {
        assert_eq!((r_f, f.time.dt), (r_r, r.time.dt));
    }

    let quick_chamber = plan(&BenchArgs {
        speed_vs_error: true,
        ladder: Ladder::Chamber,
        quick: true,
        skip_quiet: Skip::On,
        ..BenchArgs::default()
    })
    .unwrap();
    assert!(quick_chamber.threads.is_none() && quick_chamber.sizes.is_empty());
    assert_eq!(quick_chamber.ladders.len(), 1);
    let (r, case) = &quick_chamber.ladders[0][0];
    assert_eq!((*r, case.time.t_end), (25, CHAMBER_QUICK_T_END));

    let quick_sizes = plan(&BenchArgs {
        size_scaling: true,
        quick: true,
        ..BenchArgs::default()
    })
    .unwrap();
    let targets: Vec<f64> = quick_sizes.sizes.iter().map(|s| s.0).collect();
    assert_eq!(targets, [1e4, 1e5]);
    for (target, r, case) in &quick_sizes.sizes {
        assert_eq!(case.resolution.per_unit_length, *r);
        let n = case.particle_estimate();
        assert!((n / target - 1.0).abs() < 0.1, "{n} particles for {target}");
    }
}

#[test]
fn csv_quotes_text_with_commas() {
    assert_eq!(Cell::text("a,b").csv(), "\"a,b\"");
    assert_eq!(Cell::text("say \"hi\"").csv(), "\"say \"\"hi\"\"\"");
    assert_eq!(Cell::Missing.csv(), "");
    assert_eq!(Cell::Missing.display(), "n/a");
    assert_eq!(Cell::sci(Some(f64::NAN), 3), Cell::Missing);
}

#[test]
fn orders_are_log2_ratios_of_successive_errors() {
    // First order, then second order, then no convergence, then an error that grows.
    let r = [100, 200, 400, 800, 1600];
    let e = [Some(8e-2), Some(4e-2), Some(1e-2), Some(1e-2), Some(2e-2)];
    let o = orders(&r, &e);
    assert_eq!(o.len(), 5);
    assert_eq!(o[0], None);
    let close = |a: Option<f64>, b: f64| (a.unwrap() - b).abs() < 1e-12;
    assert!(close(o[1], 1.0), "{o:?}");
    assert!(close(o[2], 2.0), "{o:?}");
    assert!(close(o[3], 0.0), "{o:?}");
    assert!(close(o[4], -1.0), "{o:?}");
    // log2(L1(r) / L1(2r)) on arbitrary numbers.
    let got = observed_order(400, Some(3.7e-3), 800, Some(2.1e-3)).unwrap();
    assert!((got - (3.7e-3f64 / 2.1e-3).log2()).abs() < 1e-12);
    // Missing or non-positive errors give no order.
    assert_eq!(observed_order(25, None, 50, Some(1.0)), None);
    assert_eq!(observed_order(25, Some(1.0), 50, Some(0.0)), None);
    assert_eq!(observed_order(25, Some(1.0), 25, Some(0.5)), None);
}

#[test]
fn svg_has_one_line_per_case_and_the_legend() {
    let series = vec![
        plot::Series {
            label: "air-air (absolute L1)".to_string(),
            points: vec![(0.05, 8e-3, 100), (0.2, 4e-3, 200), (0.9, 2.2e-3, 400)],
        },
        plot::Series {
            label: "liquid-gas (L1 / max rho)".to_string(),
            points: vec![(0.1, 3e-2, 100), (0.5, 1.6e-2, 200), (2.0, 1e-2, 400)],
        },
    ];
    let svg = plot::speed_vs_error_svg(&series, "test plot").unwrap();
    let dir = temp_dir("svg");
    let path = write(&dir, "speed_vs_error.svg", &svg).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("<svg"), "not an SVG");
    assert!(text.contains("test plot"), "no title");
    assert!(text.contains("wall time"), "no x label");
    for (k, s) in series.iter().enumerate() {
        assert!(text.contains(&s.label), "no legend label {}", s.label);
        let colour = plot::hex(plot::COLOURS[k]);
        let lines = text
            .lines()
            .filter(|l| (l.contains("<polyline") || l.contains("<path")) && l.contains(&colour))
            .count();
        // The data line and the legend's sample line.
        assert!(
            lines >= 2,
            "{} polylines in {colour} for {}",
            lines,
            s.label
        );
        // One marker per point.
        let markers = text
            .lines()
            .filter(|l| l.contains("<circle") && l.contains(&colour))
            .count();
        assert_eq!(markers, s.points.len(), "markers of {}", s.label);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cpu_time_does_not_decrease_over_a_busy_loop() {
    let start = cpu::process_seconds().expect("/proc/self/stat readable");
    let mut last = start;
    let t0 = Instant::now();
    let mut x = 1.0f64;
    // Spin until the clock has advanced at least 5 ticks (or give up after 10 s of wall time).
    while last - start < 0.05 && t0.elapsed().as_secs_f64() < 10.0 {
        for i in 0..100_000 {
            x = (x * 1.000_001 + i as f64).sqrt();
        }
        let now = cpu::process_seconds().unwrap();
        assert!(now >= last, "CPU time went back from {last} to {now}");
        last = now;
    }
    std::hint::black_box(x);
    assert!(
        last - start >= 0.05,
        "CPU time did not advance: {start} -> {last}"
    );
}

#[test]
fn starved_runs_are_flagged() {
    assert!(starved(10.0, Some(3.0)));
    assert!(!starved(10.0, Some(9.5)));
    assert!(!starved(10.0, Some(19.0)), "two busy threads");
    assert!(!starved(0.05, Some(0.0)), "too short to judge");
    assert!(!starved(10.0, None));
}

#[test]
fn stat_parsing_handles_odd_command_names() {
    // utime = 250 ticks, stime = 50 ticks; the command name holds spaces and parentheses.
    let line = "4242 (my (odd) prog) R 1 2 3 4 5 6 7 8 9 10 250 50 0 0 20 0 3 0 100";
    assert_eq!(cpu::parse_stat(line), Some(3.0));
    assert_eq!(cpu::parse_stat("garbage"), None);
    assert_eq!(cpu::elapsed(Some(1.0), None), None);
}

#[test]
fn snapshots_compare_bit_for_bit() {
    let a = Snapshot {
        dim: 1,
        x: vec![0.0, 1.0],
        rho: vec![1.0, 0.125],
        phase: vec![0, 0],
        boundary: vec![false, false],
        ..Snapshot::default()
    };
    assert_eq!(first_difference(&a, &a.clone()), None);
    let mut b = a.clone();
    b.rho[1] = f64::from_bits(0.125f64.to_bits() + 1);
    let d = first_difference(&a, &b).expect("one ulp is a difference");
    assert!(d.contains("rho") && d.contains("particle 1"), "{d}");
    let mut c = a.clone();
    c.x[0] = -0.0;
    assert!(
        first_difference(&a, &c).is_some(),
        "-0.0 and 0.0 differ in bits"
    );
}

#[test]
fn flags_parse_and_match_the_defaults() {
    use clap::Parser;
    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        bench: BenchArgs,
    }
    let cli = Cli::try_parse_from(["bench"]).unwrap();
    assert_eq!(cli.bench, BenchArgs::default());
    let cli =
        Cli::try_parse_from(["bench", "--ladder", "liquid-gas", "--quick", "--out", "x"]).unwrap();
    assert_eq!(cli.bench.ladder, Ladder::LiquidGas);
    assert!(cli.bench.quick);
    assert_eq!(cli.bench.out, PathBuf::from("x"));
    let cli = Cli::try_parse_from(["bench", "--speed-vs-error", "--size-scaling"]).unwrap();
    assert!(cli.bench.speed_vs_error && cli.bench.size_scaling && !cli.bench.threads_scaling);
    let err = Cli::try_parse_from(["bench", "--ladder", "sod"])
        .err()
        .expect("rejected");
    let msg = err.to_string();
    assert!(msg.contains("sod") && msg.contains("air-air"), "{msg}");
}

#[test]
fn user_errors_are_errors_not_panics() {
    // An output path that is a file.
    let dir = temp_dir("errors");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("a-file");
    std::fs::write(&file, b"x").unwrap();
    let args = BenchArgs {
        quick: true,
        out: file.clone(),
        ..BenchArgs::default()
    };
    let e = run(&args).expect_err("a file is not an output directory");
    assert!(format!("{e:#}").contains("not a directory"), "{e:#}");
    // A missing cases directory fails before any run, naming the file.
    let args = BenchArgs {
        quick: true,
        out: dir.join("out"),
        cases: dir.join("no-such-cases"),
        ..BenchArgs::default()
    };
    let e = run(&args).expect_err("no case files");
    let msg = format!("{e:#}");
    assert!(
        msg.contains("air-air.toml") && msg.contains("--cases"),
        "{msg}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The quick ladder end to end (about a minute): `cargo test --release --lib bench -- --ignored
/// --nocapture`.
#[test]
#[ignore]
fn quick_bench() {
    let dir = temp_dir("quick");
    let args = BenchArgs {
        quick: true,
        out: dir.clone(),
        ..BenchArgs::default()
    };
    run(&args).unwrap();
    for f in [
        "speed_vs_error.csv",
        "speed_vs_error.svg",
        "threads.csv",
        "sizes.csv",
        "report.md",
    ] {
        let p = dir.join(f);
        assert!(p.is_file(), "{} missing", p.display());
    }
    let csv = std::fs::read_to_string(dir.join("speed_vs_error.csv")).unwrap();
    // 3 + 3 1D runs and 1 chamber run.
    assert_eq!(csv.lines().count(), 1 + 7, "{csv}");
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    println!("\n--- report.md ---\n{report}");
    println!("files in {}", dir.display());
}

#[test]
fn log_axes_span_whole_decades() {
    let near = |(a, b): (f64, f64), (x, y): (f64, f64)| {
        assert!(
            (a / x - 1.0).abs() < 1e-6 && (b / y - 1.0).abs() < 1e-6,
            "{a}..{b}"
        )
    };
    near(
        plot::log_range([0.03, 0.2, 41.0].into_iter()),
        (0.01, 100.0),
    );
    near(plot::log_range([2e-3, 2.6e-2].into_iter()), (1e-3, 1e-1));
    // A single value, or a power of ten, still gets a decade; nothing usable gives a default.
    let (lo, hi) = plot::log_range([1.0].into_iter());
    assert!(lo < hi);
    assert_eq!(
        plot::log_range([f64::NAN, -1.0, 0.0].into_iter()),
        (0.1, 10.0)
    );
    // Ticks at 1, 2 and 5 times a power of ten are labelled, the others are not.
    assert_eq!(plot::log_label(&1e-2), "1e-2");
    assert_eq!(plot::log_label(&(2.0 * 0.1)), "2e-1");
    assert_eq!(plot::log_label(&5.0), "5e0");
    assert_eq!(plot::log_label(&(3.0 * 0.01)), "");
    assert_eq!(plot::log_label(&0.07), "");
}

#[test]
fn size_runs_reach_the_particle_steps_at_small_sizes_only() {
    // 1e4 particles x 20 steps is 2e5 particle-steps a run: 20 runs reach 4e6.
    assert_eq!(size_runs(1e4, 20), 20);
    assert_eq!(size_runs(3e4, 20), 7);
    assert_eq!(size_runs(1e5, 20), 2);
    assert_eq!(size_runs(3e5, 20), 1);
    assert_eq!(size_runs(1e6, 20), 1);
    for &(target, _) in SIZES.iter() {
        let k = size_runs(target, SIZE_STEPS);
        assert!(k as f64 * target * SIZE_STEPS as f64 >= SIZE_MIN_PARTICLE_STEPS);
        assert!(k == 1 || (k - 1) as f64 * target * (SIZE_STEPS as f64) < SIZE_MIN_PARTICLE_STEPS);
    }
}
