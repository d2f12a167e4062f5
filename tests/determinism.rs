//! The same case gives the same numbers bit for bit whatever the thread count: every sum runs
//! in a fixed order (per particle, over a neighbour list in cell order), and reductions are
//! sequential or order-independent (min/max).

use std::path::Path;

use sphview::case::Case;
use sphview::sph::{AnySimulation, Snapshot};

fn run_on(threads: usize, steps: usize) -> Snapshot {
    let case = Case::load(
        Path::new("cases/chamber-air-air.toml"),
        &["resolution.per_unit_length=25".into()],
    )
    .unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut sim = AnySimulation::new(&case).unwrap();
        for _ in 0..steps {
            sim.step().unwrap();
        }
        sim.snapshot()
    })
}

#[test]
fn one_and_two_threads_agree_bit_for_bit() {
    let a = run_on(1, 30);
    let b = run_on(2, 30);
    let fields: [(&str, &Vec<f64>, &Vec<f64>); 8] = [
        ("x", &a.x, &b.x),
        ("y", &a.y, &b.y),
        ("u", &a.u, &b.u),
        ("v", &a.v, &b.v),
        ("rho", &a.rho, &b.rho),
        ("n_sum", &a.n_sum, &b.n_sum),
        ("p", &a.p, &b.p),
        ("e", &a.e, &b.e),
    ];
    for (name, x, y) in fields {
        assert_eq!(x.len(), y.len());
        for (i, (p, q)) in x.iter().zip(y.iter()).enumerate() {
            assert_eq!(
                p.to_bits(),
                q.to_bits(),
                "{name}[{i}]: {p} (1 thread) vs {q} (2 threads)"
            );
        }
    }
    // The chamber has moved: the comparison is not of an initial state.
    assert!(a.u.iter().any(|u| u.abs() > 1e-3));
}
