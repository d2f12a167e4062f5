//! Case files: every shipped case loads; every file of the invalid corpus is rejected with its
//! named message (the `# expect:` line at its top; where `# key:` and `# allowed:` lines
//! follow, the message names that key and says that); `--set` overrides reach the case.

use std::path::Path;

use sphview::case::{Case, CaseError};
use sphview::sph::params::{Preset, SchemeParams};

#[test]
fn shipped_cases_load() {
    let mut count = 0;
    for entry in std::fs::read_dir("cases").expect("cases/ exists") {
        let path = entry.expect("readable").path();
        if path.extension().is_some_and(|e| e == "toml") {
            Case::load(&path, &[]).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            count += 1;
        }
    }
    assert!(
        count >= 4,
        "expected the four benchmark cases, found {count}"
    );
}

#[test]
fn invalid_corpus_is_rejected_with_named_messages() {
    let dir = Path::new("tests/invalid");
    let mut checked = 0;
    for entry in std::fs::read_dir(dir).expect("tests/invalid exists") {
        let path = entry.expect("readable").path();
        let text = std::fs::read_to_string(&path).expect("readable");
        let expect = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect: "))
            .unwrap_or_else(|| panic!("{}: first line must be '# expect: ...'", path.display()))
            .to_string();
        let err = match Case::load(&path, &[]).and_then(|c| {
            // Some errors appear only when the lattice or the reference is built.
            sphview::validation::exact_reference(&c)?;
            sphview::sedov::compare::reference(&c)?;
            sphview::sph::AnySimulation::new(&c).map(|_| ())
        }) {
            Ok(()) => panic!(
                "{} was accepted; expected an error containing {expect:?}",
                path.display()
            ),
            Err(e) => e.to_string(),
        };
        assert!(
            err.contains(&expect),
            "{}: message {err:?} does not contain {expect:?}",
            path.display()
        );
        for (tag, what) in [("# key: ", "key"), ("# allowed: ", "allowed phrase")] {
            if let Some(want) = text.lines().find_map(|l| l.strip_prefix(tag)) {
                assert!(
                    err.contains(want),
                    "{}: message {err:?} does not contain the {what} {want:?}",
                    path.display()
                );
            }
        }
        assert!(
            err.contains(&path.display().to_string()),
            "{err:?} does not name the file"
        );
        assert!(!err.contains('\n'), "{err:?} is not one line");
        checked += 1;
    }
    assert!(
        checked >= 20,
        "the corpus should hold at least 20 files, found {checked}"
    );
}

#[test]
fn type_errors_keep_the_line_and_column() {
    let path = Path::new("tests/invalid/resolution-float.toml");
    let e = Case::load(path, &[]).unwrap_err();
    assert!(matches!(&e, CaseError::Key { key, .. } if key == "resolution.per_unit_length"));
    assert!(
        e.to_string().starts_with(
            "tests/invalid/resolution-float.toml:10:19: resolution.per_unit_length = 50.5: must be a whole number of particles per unit length, from 2 to 1000000"
        ),
        "{e}"
    );
}

#[test]
fn missing_file_is_named() {
    let err = Case::load(Path::new("cases/no-such-case.toml"), &[]).unwrap_err();
    assert!(matches!(err, CaseError::Io { .. }));
    assert!(
        err.to_string()
            .starts_with("cases/no-such-case.toml: cannot read"),
        "{err}"
    );
}

#[test]
fn overrides_reach_the_case() {
    let c = Case::load(
        Path::new("cases/air-air.toml"),
        &[
            "scheme.alpha_rho=0.0".into(),
            "resolution.per_unit_length=800".into(),
            "region.1.rho=0.25".into(),
            "kernel.eta=1.4".into(),
        ],
    )
    .expect("valid overrides");
    assert_eq!(c.scheme.alpha_rho, 0.0);
    assert_eq!(c.resolution.per_unit_length, 800);
    assert_eq!(c.regions[1].rho, 0.25);
    assert_eq!(c.kernel.eta, 1.4);
}

#[test]
fn bad_overrides_are_named() {
    let path = Path::new("cases/air-air.toml");
    for (set, expect) in [
        ("scheme.alpha_rho", "expected key=value"),
        (
            "scheme.alpha_rhoo=1",
            "(after --set): scheme.alpha_rhoo is not a key under [scheme]",
        ),
        (
            "resolution.per_unit_length=1.5",
            "(after --set): resolution.per_unit_length = 1.5: must be a whole number of particles per unit length, from 2 to 1000000",
        ),
        (
            "phase.0.gamma=\"1.4\"",
            "phase[0].gamma = \"1.4\": must be a number greater than 1",
        ),
        ("region.7.rho=1", "index 7 is past the end of region"),
        (
            "scheme.alpha_rho=-3",
            "scheme.alpha_rho = -3: must lie in [0, 10]",
        ),
    ] {
        let e = Case::load(path, &[set.into()]).unwrap_err().to_string();
        assert!(e.contains(expect), "--set {set}: {e}");
    }
}

#[test]
fn chamber_lattice_anchor_keeps_region_mass_exact() {
    // At 25 per unit length, cells laid from -3 put a row of particles on x = +-0.5; the
    // `auto` anchor centres the lattice on the origin instead, so the high region's particle
    // mass equals its exact mass (a 1 x 1 square of density 1).
    for res in [25, 50] {
        let c = Case::load(
            Path::new("cases/chamber-air-air.toml"),
            &[format!("resolution.per_unit_length={res}")],
        )
        .expect("valid");
        let lat = sphview::sph::setup::lattice::<glam::DVec2>(&c).expect("lattice");
        let vol = c.dx() * c.dx();
        let high: f64 = lat
            .sites
            .iter()
            .filter(|s| s.region == 1 && !s.boundary)
            .map(|_| 1.0 * vol)
            .sum();
        assert!(
            (high - 1.0).abs() < 1e-9,
            "res {res}: high-region mass {high}"
        );
        let exact = sphview::sph::setup::exact_region_measures(&c);
        assert!(
            (exact[1] - 1.0).abs() < 1e-12 && (exact[0] - 24.0).abs() < 1e-12,
            "{exact:?}"
        );
    }
}

#[test]
fn a_disc_region_owns_the_sites_inside_its_circle() {
    // The chamber with a disc of radius 0.55 in place of its square (its centre off the
    // lattice's symmetry, so sites lie at every distance from it).
    let text = std::fs::read_to_string("cases/chamber-air-air.toml").unwrap();
    let square = "box = { min = [-0.5, -0.5], max = [0.5, 0.5] }";
    assert!(text.contains(square));
    let text = text.replace(square, "disc = { centre = [0.013, -0.021], radius = 0.55 }");
    for res in [25, 50] {
        let c = Case::from_toml(
            &text,
            "disc.toml",
            &[format!("resolution.per_unit_length={res}")],
        )
        .expect("valid");
        let (centre, r) = ([0.013, -0.021], 0.55);
        let lat = sphview::sph::setup::lattice::<glam::DVec2>(&c).expect("lattice");
        let mut inside = 0;
        for s in lat.sites.iter().filter(|s| !s.boundary) {
            let d = (s.x.x - centre[0]).hypot(s.x.y - centre[1]);
            assert_eq!(s.region == 1, d < r, "res {res}: the site {:?} at {d}", s.x);
            inside += (d < r) as usize;
        }
        // The lattice's count of the disc's area, to the lattice's own error.
        let area = std::f64::consts::PI * r * r;
        let lattice_area = inside as f64 * c.dx() * c.dx();
        assert!(
            (lattice_area - area).abs() < 4.0 * r * c.dx(),
            "{lattice_area} {area}"
        );
        // The region's measure is the disc's area (its edge resolved by halving the tiles it crosses).
        let m = sphview::sph::setup::exact_region_measures(&c);
        assert!(((m[1] - area) / area).abs() < 1e-7, "{m:?} against {area}");
        // The two share the domain, to the round-off of the edge cells' many small sums.
        assert!((m[0] + m[1] - 25.0).abs() < 1e-7, "{m:?}");
        // Inside its bounding square but outside the circle: the ambient region's.
        let corner = [centre[0] + 0.5, centre[1] + 0.5];
        assert_eq!(sphview::case::region_at(&c, &corner), Some(0));
        assert_eq!(
            sphview::case::region_at(&c, &[centre[0] + 0.549, centre[1]]),
            Some(1)
        );
    }
}

#[test]
fn auto_anchor_moves_sites_off_region_faces() {
    // Cell centres from x = 0 at spacing 0.1 put a site on the face at x = 0.55; `auto`
    // centres the lattice on the origin instead, and `min` keeps the site on the face.
    let text = std::fs::read_to_string("tests/invalid/exact-one-state.toml").unwrap();
    let text = text
        .replace("per_unit_length = 50", "per_unit_length = 10")
        .replace("box = { min = [-1.0], max = [2.0] }", "box = { min = [-1.0], max = [2.0] }\n[[region]]\nphase = \"air\"\nrho = 0.5\np = 0.5\nbox = { min = [0.55], max = [2.0] }");
    let c = Case::from_toml(&text, "anchor.toml", &[]).expect("valid");
    assert_eq!(
        sphview::sph::setup::resolve_anchor(&c),
        sphview::case::Anchor::Origin
    );
    let c = Case::from_toml(&text, "anchor.toml", &["resolution.anchor=\"min\"".into()]).unwrap();
    assert_eq!(
        sphview::sph::setup::resolve_anchor(&c),
        sphview::case::Anchor::Min
    );
    assert!(sphview::validation::exact_reference(&c).is_ok());
}

/// The case file `file` with the overrides `sets`, which must load.
fn load_with(file: &str, sets: &[&str]) -> Case {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Case::load(Path::new(file), &sets).unwrap_or_else(|e| panic!("{file} {sets:?}: {e}"))
}

#[test]
fn presets_fill_the_scheme_and_a_preset_on_the_command_line_starts_it_over() {
    let load = |file: &str, sets: &[&str]| load_with(file, sets).params();
    // The shipped study case: its preset, with its own keys over it.
    let study = load("cases/air-air.toml", &[]);
    assert_eq!(study.preset, Preset::Study);
    assert_eq!((study.alpha_e, study.beta_e), (0.5, 1.0));
    // A case that names no preset gets the case default.
    assert_eq!(
        load("cases/hard/sedov.toml", &[]),
        Preset::CASE_DEFAULT.params()
    );
    // `--set scheme.preset=...` drops the file's scheme keys; later `--set` keys apply on top.
    for p in Preset::ALL {
        let set = format!("scheme.preset={}", p.label());
        assert_eq!(load("cases/air-air.toml", &[&set]), p.params(), "{set}");
        let over = load("cases/air-air.toml", &[&set, "scheme.alpha_v=3.0"]);
        assert_eq!(
            over,
            SchemeParams {
                alpha_v: 3.0,
                ..p.params()
            },
            "{set}"
        );
    }
}

/// A case that names no `kernel.eta` takes its preset's (`Preset::eta`): the robust preset's
/// 1.1 in 1D, the study's 1.2, and 1.2 in 2D; a named one wins, in the file or on the command
/// line.
#[test]
fn the_kernel_eta_comes_from_the_preset_unless_named() {
    let eta = |file: &str, sets: &[&str]| load_with(file, sets).kernel.eta;
    // 1D: the study case as written, then with the robust preset, and a named eta.
    assert_eq!(eta("cases/air-air.toml", &[]), 1.2);
    assert_eq!(eta("cases/air-air.toml", &["scheme.preset=robust"]), 1.1);
    assert_eq!(
        eta(
            "cases/air-air.toml",
            &["scheme.preset=robust", "kernel.eta=1.3"]
        ),
        1.3
    );
    // A file with no [scheme] and no [kernel] runs the case default.
    assert_eq!(
        eta("cases/hard/leblanc.toml", &[]),
        Preset::CASE_DEFAULT.eta(1)
    );
    assert_eq!(
        eta("cases/hard/leblanc.toml", &["scheme.preset=study"]),
        1.2
    );
    // 2D keeps 1.2 with either preset; the chamber's file names its eta.
    assert_eq!(eta("cases/hard/sedov.toml", &["kernel.eta=1.25"]), 1.25);
    let text = std::fs::read_to_string("cases/hard/sedov.toml").unwrap();
    let text = text.replace("eta = 1.2\n", "");
    assert!(!text.contains("eta ="));
    for p in Preset::ALL {
        let set = format!("scheme.preset={}", p.label());
        let c = Case::from_toml(&text, "sedov-no-eta.toml", &[set]).unwrap();
        assert_eq!(c.kernel.eta, 1.2, "{p:?}");
    }
}
