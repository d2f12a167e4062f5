use super::plan::*;
use super::table::*;
use super::*;
use crate::case::ReferenceKind;

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn air() -> (String, Case) {
    let text = std::fs::read_to_string("cases/air-air.toml").unwrap();
    let case = Case::from_toml(&text, "cases/air-air.toml", &[]).unwrap();
    (text, case)
}

fn grid(vary: &[&str]) -> Grid {
    Grid {
        source: "cases/air-air.toml".into(),
        set: vec![],
        vary: parse_varies(&strings(vary), &[]).unwrap(),
    }
}

#[test]
fn ranges_give_round_values() {
    let g = grid(&[
        "alpha_rho=0:1:11",
        "resolution=100:400:4",
        "time.dt=1e-7,2e-8",
    ]);
    assert_eq!(
        g.vary[0].values,
        strings(&[
            "0", "0.1", "0.2", "0.3", "0.4", "0.5", "0.6", "0.7", "0.8", "0.9", "1"
        ])
    );
    assert_eq!(g.vary[0].key, "scheme.alpha_rho");
    assert_eq!(g.vary[1].values, strings(&["100", "200", "300", "400"]));
    assert_eq!(g.vary[1].key, "resolution.per_unit_length");
    assert_eq!(g.vary[1].column, "per_unit_length");
    assert_eq!(g.vary[2].values, strings(&["1e-7", "2e-8"]));
    assert_eq!(number_text(0.1 + 0.2), "0.3");
    assert_eq!(number_text(-2.5e-5), "-2.5e-5");
    assert_eq!(number_text(1e20), "1e20");
    assert_eq!(g.len(), 11 * 4 * 2);
}

#[test]
fn points_run_the_last_key_fastest() {
    let g = grid(&["alpha_rho=0,1", "beta_rho=0,1,2"]);
    let p = g.points();
    assert_eq!(p.len(), 6);
    assert_eq!(p[0].id, "0000");
    assert_eq!(p[1].values, strings(&["0", "1"]));
    assert_eq!(p[3].values, strings(&["1", "0"]));
    assert_eq!(
        p[5].overrides,
        strings(&["scheme.alpha_rho=1", "scheme.beta_rho=2"])
    );
    assert_eq!(g.indices(&p[5]), Some(vec![1, 2]));
}

#[test]
fn bad_varies_name_the_flag_the_key_and_what_is_allowed() {
    let err = |v: &[&str], set: &[&str]| {
        parse_varies(&strings(v), &strings(set))
            .err()
            .map(|e| e.0)
            .unwrap_or_default()
    };
    let e = err(&["foo=1,2"], &[]);
    assert!(
        e.contains("--vary foo=1,2") && e.contains("unknown key") && e.contains("alpha_rho"),
        "{e}"
    );
    let e = err(&["alpha_rho=0:1"], &[]);
    assert!(e.contains("A:B:N"), "{e}");
    let e = err(&["alpha_rho=0:1:0"], &[]);
    assert!(e.contains("N = \"0\"") && e.contains("from 1 to"), "{e}");
    let e = err(&["alpha_rho=0:x:3"], &[]);
    assert!(e.contains("B = \"x\""), "{e}");
    let e = err(&["alpha_rho=1,2,1"], &[]);
    assert!(e.contains("twice"), "{e}");
    let e = err(&["alpha_rho=1,2", "scheme.alpha_rho=3,4"], &[]);
    assert!(e.contains("varied twice"), "{e}");
    let e = err(&["alpha_rho=1,2"], &["scheme.alpha_rho=0.3"]);
    assert!(e.contains("also fixed by --set"), "{e}");
    let e = err(&["alpha_rho"], &[]);
    assert!(e.contains("KEY=A:B:N"), "{e}");
    assert!(err(&[], &[]).contains("nothing to vary"));
    let e = err(&["alpha_rho=0:1:1000", "beta_rho=0:1:1000"], &[]);
    assert!(e.contains("more than 100000 runs"), "{e}");
    // Values out of a key's range are caught when the grid's cases load.
    let (text, _) = air();
    let g = grid(&["alpha_rho=0:20:3"]);
    let e = g.check(&text, "cases/air-air.toml").unwrap_err().0;
    assert!(
        e.contains("--vary")
            && e.contains("alpha_rho=20")
            && e.contains("scheme.alpha_rho")
            && e.contains("[0, 10]"),
        "{e}"
    );
}

#[test]
fn the_cases_own_point_is_found_on_the_grid_or_added() {
    let (_, case) = air();
    let on = grid(&["alpha_rho=0:1:11", "beta_rho=0:2:5"]);
    let p = on.case_point(&case).unwrap();
    assert_eq!(p.values, strings(&["0.5", "1"]));
    assert_ne!(p.id, CASE_POINT);
    assert_eq!(on.points().iter().find(|q| q.id == p.id), Some(&p));
    let off = grid(&["alpha_rho=0,0.3", "resolution=100,200"]);
    let p = off.case_point(&case).unwrap();
    assert_eq!(p.id, CASE_POINT);
    assert_eq!(p.values, strings(&["0.5", "400"]));
    assert!(p.overrides.is_empty());
}

#[test]
fn objectives_parse_weighted_sums_of_norms() {
    let m = metrics(ReferenceKind::Exact);
    let o = Objective::parse("l1_rho + 0.5*l1_p", &m).unwrap();
    let mut v = vec![None; m.len()];
    let idx = |n: &str| m.iter().position(|x| x.name == n).unwrap();
    v[idx("l1_rho")] = Some(2.0);
    assert_eq!(o.of(&v), None);
    v[idx("l1_p")] = Some(4.0);
    assert_eq!(o.of(&v), Some(4.0));
    assert_eq!(o.single(), None);
    assert_eq!(
        Objective::parse("l1_rho", &m).unwrap().single(),
        Some(idx("l1_rho"))
    );
    for (bad, what) in [
        ("l1_x", "unknown column \"l1_x\""),
        ("shock_right", "unknown column"),
        ("-1*l1_rho", "weight \"-1\""),
        ("nan*l1_rho", "weight"),
    ] {
        let e = Objective::parse(bad, &m).unwrap_err().0;
        assert!(
            e.contains(what) && e.contains("l1_rho, l2_rho"),
            "{bad}: {e}"
        );
    }
    let e = Objective::parse("l1_rho", &metrics(ReferenceKind::None))
        .unwrap_err()
        .0;
    assert!(e.contains("no reference"), "{e}");
    let g = metrics(ReferenceKind::Grid);
    assert!(Objective::parse("l1_rho+axis_l1_p", &g).is_ok());
}

fn summary(status: &str) -> serde_json::Value {
    serde_json::json!({
        "status": status,
        "t": 0.2,
        "steps": 2000,
        "wall_s": 0.5,
        "cpu_s": 0.4,
        "blow_up": if status == "blow-up" { serde_json::json!({"step": 7}) } else { serde_json::Value::Null },
        "errors": {
            "absolute": [
                ["rho", {"l1": 1e-3, "l2": 2e-3, "linf": 3e-2}],
                ["u", {"l1": 4e-3, "l2": 5e-3, "linf": 6e-2}],
                ["p", {"l1": 7e-3, "l2": 8e-3, "linf": 9e-2}],
                ["e", {"l1": 1e-2, "l2": 2e-2, "linf": null}]
            ],
            "shocks": [["right", 0.75]],
            "contact": -0.5
        }
    })
}

#[test]
fn rows_read_the_summary_and_leave_unfinished_runs_blank() {
    let m = metrics(ReferenceKind::Exact);
    let o = Objective::parse("l1_rho+l1_u", &m).unwrap();
    let g = grid(&["alpha_rho=0,1"]);
    let p = &g.points()[1];
    let r = row_from_summary(p, &summary("finished"), &m, &o);
    let get = |n: &str| r.values[m.iter().position(|x| x.name == n).unwrap()];
    assert_eq!(r.outcome, Outcome::Finished);
    assert_eq!(get("l1_rho"), Some(1e-3));
    assert_eq!(get("linf_p"), Some(9e-2));
    assert_eq!(get("linf_e"), None);
    assert_eq!(get("shock_right"), Some(0.75));
    assert_eq!(get("shock_left"), None);
    assert_eq!(get("contact"), Some(-0.5));
    assert_eq!(r.objective, Some(1e-3 + 4e-3));
    assert_eq!(
        (r.steps, r.wall_s, r.cpu_s),
        (Some(2000), Some(0.5), Some(0.4))
    );
    let b = row_from_summary(p, &summary("blow-up"), &m, &o);
    assert_eq!(b.outcome, Outcome::BlowUp);
    assert!(b.values.iter().all(Option::is_none) && b.objective.is_none());
    assert!(b.message.as_deref().unwrap().contains("\"step\":7"));
    let text = csv(&g, &m, &[r.clone(), b.clone()]);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "run,alpha_rho,outcome,t,steps,l1_rho,l2_rho,linf_rho,l1_u,l2_u,linf_u,l1_p,l2_p,linf_p,l1_e,l2_e,linf_e,shock_left,shock_right,contact,objective,wall_s,cpu_s"
    );
    assert_eq!(
        lines[1],
        "0001,1,finished,2e-1,2000,1e-3,2e-3,3e-2,4e-3,5e-3,6e-2,7e-3,8e-3,9e-2,1e-2,2e-2,,,7.5e-1,-5e-1,5e-3,5e-1,4e-1"
    );
    assert!(
        lines[2].starts_with("0001,1,blow-up,2e-1,2000,,,"),
        "{}",
        lines[2]
    );
    assert_eq!(
        best(&[b.clone(), r.clone()]).map(|x| x.outcome),
        Some(Outcome::Finished)
    );
    assert!(best(&[b]).is_none());
}

#[test]
fn a_run_dir_without_summary_is_missing_or_an_error() {
    let m = metrics(ReferenceKind::Exact);
    let o = Objective::parse("l1_rho", &m).unwrap();
    let g = grid(&["alpha_rho=0,1"]);
    let dir = std::env::temp_dir().join(format!("sphview-sweep-unit-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let p = &g.points()[0];
    assert_eq!(read_row(&dir, p, &m, &o).outcome, Outcome::Missing);
    std::fs::write(dir.join("summary.json"), "{ not json").unwrap();
    assert_eq!(read_row(&dir, p, &m, &o).outcome, Outcome::Missing);
    std::fs::write(dir.join("error.txt"), "disk full\n").unwrap();
    let r = read_row(&dir, p, &m, &o);
    assert_eq!(
        (r.outcome, r.message.as_deref()),
        (Outcome::Error, Some("disk full"))
    );
    std::fs::write(dir.join("summary.json"), summary("interrupted").to_string()).unwrap();
    let r = read_row(&dir, p, &m, &o);
    assert_eq!(r.outcome, Outcome::Interrupted);
    assert!(!r.outcome.is_done());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn heat_maps_take_the_least_value_per_cell() {
    let g = grid(&["alpha_rho=0,1", "beta_rho=0,1,2", "eta=1.2,1.4"]);
    let m = metrics(ReferenceKind::Exact);
    let o = Objective::parse("l1_rho", &m).unwrap();
    let rows: Vec<Row> = g
        .points()
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let mut s = summary(if k == 5 { "blow-up" } else { "finished" });
            s["errors"]["absolute"][0][1]["l1"] = serde_json::json!(10.0 + k as f64);
            row_from_summary(p, &s, &m, &o)
        })
        .collect();
    let f: Box<dyn Fn(&Row) -> Option<f64>> = Box::new(|r: &Row| r.objective);
    let (_, case) = air();
    let heats = plot::heat_maps(&g, &rows, &[("l1_rho".into(), f)], 0, 1, None);
    let h = &heats[0];
    assert_eq!((h.x_labels.len(), h.y_labels.len()), (2, 3));
    // Cell (alpha 0, beta 2) holds runs 4 (eta 1.2) and 5 (eta 1.4, blew up): 14.
    assert_eq!(h.values[2 * 2], 14.0);
    assert_eq!(h.values[0], 10.0);
    assert_eq!(h.values[2 * 2 + 1], 10.0 + 10.0);
    assert_eq!(h.best, Some((0, 0)));
    assert_eq!(h.case, None);
    let svg = plot::heat_figure("t", "notes", &heats).unwrap();
    assert!(
        svg.contains("1.00e1") && svg.contains("2.00e1"),
        "values written in the cells"
    );
    // The case's point is framed when it is on the grid.
    let g2 = grid(&["alpha_rho=0:1:11", "beta_rho=0:2:5"]);
    let cp = g2.case_point(&case);
    let h2 = plot::heat_maps(
        &g2,
        &[],
        &[("x".into(), Box::new(|_: &Row| None))],
        0,
        1,
        cp.as_ref(),
    );
    assert_eq!(h2[0].case, Some((5, 2)));
    assert!(h2[0].values.iter().all(|v| v.is_nan()) && h2[0].best.is_none());
}

#[test]
fn jobs_are_quoted_shell_commands() {
    assert_eq!(shell_quote("a/b-c.toml"), "a/b-c.toml");
    assert_eq!(shell_quote("it's here"), r"'it'\''s here'");
    assert_eq!(shell_quote(""), "''");
    let g = grid(&["mass_flux_field=rho,n"]);
    let p = &g.points()[1];
    let line = emit::command(
        Path::new("/bin/sphview"),
        Path::new("/w/my sweep/case.toml"),
        Path::new("/w/my sweep/runs"),
        p,
        true,
    );
    assert_eq!(
        line,
        "/bin/sphview --headless --quiet --threads 1 --case '/w/my sweep/case.toml' --set scheme.mass_flux_field=n --out '/w/my sweep/runs/0001'"
    );
    let s = emit::slurm_script(
        Path::new("/w/jobs.txt"),
        12,
        Path::new("/w"),
        Path::new("/bin/sphview"),
    );
    assert!(
        s.contains("#SBATCH --array=1-12")
            && s.contains("sed -n \"${SLURM_ARRAY_TASK_ID}p\" /w/jobs.txt"),
        "{s}"
    );
}

#[test]
fn best_toml_is_a_loadable_case() {
    let (text, _) = air();
    let out = plan::case_text_with(
        &text,
        "cases/air-air.toml",
        &strings(&["resolution.per_unit_length=50", "scheme.alpha_rho=0.3"]),
    )
    .unwrap();
    let c = Case::from_toml(&out, "best.toml", &[]).unwrap();
    assert_eq!(c.scheme.alpha_rho, 0.3);
    assert_eq!(c.resolution.per_unit_length, 50);
    assert_eq!(c.regions.len(), 2);
}

#[test]
fn a_sedov_row_reads_the_disc_the_shock_the_shell_and_the_spread() {
    let m = metrics(ReferenceKind::Sedov);
    let names: Vec<&str> = m.iter().map(|x| x.name.as_str()).collect();
    assert_eq!(
        names,
        ["l1_rho", "l1_u", "l1_p", "shock", "shell", "spread"]
    );
    let o = Objective::parse("l1_rho", &m).unwrap();
    // An offset is not a norm: the objective refuses it; the spread is never negative.
    assert!(Objective::parse("shell", &m).is_err());
    assert!(Objective::parse("l1_rho+0.01*spread", &m).is_ok());
    let s = serde_json::json!({
        "status": "finished",
        "t": 0.6,
        "steps": 806,
        "sedov_errors": {
            "disc": {"rho": 0.5, "u": 0.25, "p": 0.125},
            "shock_spacings": 1.06,
            "shell_spacings": 0.52,
            "shock_spread_spacings": 0.66,
        },
    });
    let g = grid(&["alpha_rho=0,1"]);
    let r = row_from_summary(&g.points()[0], &s, &m, &o);
    assert_eq!(r.outcome, Outcome::Finished);
    assert_eq!(
        r.values,
        [
            Some(0.5),
            Some(0.25),
            Some(0.125),
            Some(1.06),
            Some(0.52),
            Some(0.66)
        ]
    );
    assert_eq!(r.objective, Some(0.5));
}
