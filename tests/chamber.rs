//! The 2D shock chamber: finite fields, the square's symmetries kept to round-off, and the
//! region masses on the lattice.

mod common;
use std::collections::HashMap;
use std::path::Path;

use glam::DVec2;
use sphview::case::Case;
use sphview::headless::{self, RunOptions};
use sphview::sph::setup::lattice;
use sphview::status::{NoObserver, Outcome};

#[test]
fn chamber_stays_finite_and_symmetric() {
    // 25 per unit length (22,500 particles) keeps the test short; 50 is the case default and
    // is run by the headless command in the README.
    let over = vec![
        "resolution.per_unit_length=25".to_string(),
        "time.t_end=0.25".to_string(),
    ];
    let case = Case::load(Path::new("cases/chamber-air-air.toml"), &over).unwrap();
    let dir = std::env::temp_dir().join(format!("sphview-chamber-{}", std::process::id()));
    let opts = RunOptions {
        out_dir: Some(dir.clone()),
        ..Default::default()
    };
    let r = headless::run(&case, &opts, &mut NoObserver).unwrap();
    assert_eq!(
        r.summary.status,
        Outcome::Finished,
        "{:?}",
        r.summary.blow_up
    );
    let s = &r.snapshot;
    let sites = lattice::<DVec2>(&case).unwrap().sites;
    let dx = case.dx();
    let key = |p: DVec2| {
        (
            (p.x / dx * 2.0).round() as i64,
            (p.y / dx * 2.0).round() as i64,
        )
    };
    let index: HashMap<(i64, i64), usize> = sites
        .iter()
        .enumerate()
        .map(|(i, st)| (key(st.x), i))
        .collect();
    let scale = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let (rs, ps, us) = (scale(&s.rho), scale(&s.p), scale(&s.u).max(1e-300));
    let mut worst: f64 = 0.0;
    for (i, st) in sites.iter().enumerate() {
        assert!(
            s.rho[i].is_finite() && s.p[i].is_finite() && s.u[i].is_finite() && s.v[i].is_finite()
        );
        let (kx, ky) = key(st.x);
        let mirror = index[&(-kx, ky)];
        let swap = index[&(ky, kx)];
        worst = worst
            .max((s.rho[i] - s.rho[mirror]).abs() / rs)
            .max((s.p[i] - s.p[mirror]).abs() / ps)
            .max((s.u[i] + s.u[mirror]).abs() / us)
            .max((s.x[i] + s.x[mirror]).abs())
            .max((s.rho[i] - s.rho[swap]).abs() / rs)
            .max((s.u[i] - s.v[swap]).abs() / us)
            .max((s.x[i] - s.y[swap]).abs());
    }
    // Round-off only: the summation order differs between mirror particles.
    assert!(worst < 1e-10, "symmetry broken by {worst:e}");
    assert!(r.summary.conservation_drift.momentum < 1e-12);
    assert!(r.summary.conservation_drift.energy.abs() < 1e-4);
    let csv = std::fs::read_to_string(dir.join("profiles.csv")).unwrap();
    assert!(csv.starts_with("x,y,rho,n,n_sum,u,v,p,e,phase,boundary\n"));
    assert_eq!(csv.lines().count(), s.len() + 1);
    let summary = common::summary(&dir);
    assert_eq!(summary["dim"], 2);
    // Region faces fall between particles, so each region's particle mass is exact.
    for r in summary["region_mass"].as_array().unwrap() {
        assert!(r["relative_error"].as_f64().unwrap().abs() < 1e-12, "{r}");
    }
    // The grid reference was compared along the +x semi-axis: SPH at 25 per unit against a
    // 60-cell reference at t = 0.25 is within a few per cent (a failure means the comparison
    // or the scheme broke, not resolution: both are coarse but converging).
    let g = r.summary.grid_errors.as_ref().expect("grid comparison");
    assert!(
        g.axis_particles > 20,
        "{} particles on the axis",
        g.axis_particles
    );
    assert!(
        g.axis_scaled.rho < 0.05 && g.plane_scaled.rho < 0.05,
        "{g:?}"
    );
    let axis = std::fs::read_to_string(dir.join("axis.csv")).unwrap();
    assert!(axis.starts_with("x,y,rho,u,p,e,rho_ref,u_ref,p_ref,e_ref\n"));
    let _ = std::fs::remove_dir_all(&dir);
}
