//! sphview: a number-density SPH solver for compressible multiphase shock physics, with the
//! exact stiffened-gas Riemann reference, case files, headless validation runs, a terminal UI
//! and Rerun recordings.
//!
//! The numerical core (`sph`) knows nothing of threads, terminals or Rerun; `recording` is the
//! only module that imports `rerun`, `tui` the only one that talks to the terminal.

pub mod bench;
pub mod case;
pub mod cputime;
pub mod frames;
pub mod grid;
pub mod headless;
pub mod progress;
pub mod recording;
pub mod report;
pub mod riemann;
pub mod sedov;
pub mod sph;
pub mod status;
pub mod sweep;
pub mod tui;
pub mod validation;
pub mod worker;
