//! Exact Riemann solver for two stiffened gases.
//!
//! Each side obeys `p = (gamma - 1) rho e - gamma p_ref` with its own `gamma` and `p_ref`.
//! Following Toro ("Riemann Solvers and Numerical Methods for Fluid Dynamics", chapter 4),
//! every ideal-gas formula holds on one side once `p` is replaced by that side's shifted
//! pressure `p + p_ref`; the sound speed is `c^2 = gamma (p + p_ref) / rho`.
//! The two sides shift by different amounts, so the star pressure is solved for as its
//! height above the lowest admissible pressure `max(-p_ref_L, -p_ref_R)`, from which both
//! sides' shifted pressures follow without cancellation.

use thiserror::Error;

/// Largest number of iterations for the star pressure.
const MAX_ITERATIONS: usize = 100;
/// Relative change of the star pressure at which the iteration stops.
const TOLERANCE: f64 = 1e-14;
/// Star pressures closer than this to the vacuum limit `p + p_ref = 0` count as a vacuum:
/// below it their height above that limit would be subnormal and lose its digits.
const VACUUM_HEIGHT: f64 = f64::MIN_POSITIVE;

/// Equation-of-state parameters of one stiffened gas, `p = (gamma - 1) rho e - gamma p_ref`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gas {
    /// Ratio of specific heats; must exceed 1.
    pub gamma: f64,
    /// Stiffening pressure; 0 for an ideal gas.
    pub p_ref: f64,
}

impl Gas {
    /// A stiffened gas with the given `gamma` and `p_ref`.
    pub const fn new(gamma: f64, p_ref: f64) -> Self {
        Self { gamma, p_ref }
    }

    /// An ideal gas (`p_ref = 0`).
    pub const fn ideal(gamma: f64) -> Self {
        Self { gamma, p_ref: 0.0 }
    }

    /// Sound speed `sqrt(gamma (p + p_ref) / rho)`.
    pub fn sound_speed(&self, rho: f64, p: f64) -> f64 {
        (self.gamma * (p + self.p_ref) / rho).sqrt()
    }

    /// Specific internal energy `e = (p + gamma p_ref) / ((gamma - 1) rho)`.
    pub fn internal_energy(&self, rho: f64, p: f64) -> f64 {
        (p + self.gamma * self.p_ref) / ((self.gamma - 1.0) * rho)
    }

    /// Pressure from density and specific internal energy.
    pub fn pressure(&self, rho: f64, e: f64) -> f64 {
        (self.gamma - 1.0) * rho * e - self.gamma * self.p_ref
    }

    /// Isentrope constant `(p + p_ref) / rho^gamma`, unchanged along a rarefaction.
    pub fn isentrope(&self, rho: f64, p: f64) -> f64 {
        (p + self.p_ref) / rho.powf(self.gamma)
    }
}

/// A primitive state: density, velocity, pressure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Primitive {
    /// Density.
    pub rho: f64,
    /// Velocity.
    pub u: f64,
    /// Pressure.
    pub p: f64,
}

impl Primitive {
    /// A primitive state from density, velocity and pressure.
    pub const fn new(rho: f64, u: f64, p: f64) -> Self {
        Self { rho, u, p }
    }
}

/// The solution at one point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Density.
    pub rho: f64,
    /// Velocity.
    pub u: f64,
    /// Pressure.
    pub p: f64,
    /// Specific internal energy, from the EOS of the side of the contact the point lies on.
    pub e: f64,
}

/// One of the two nonlinear waves, described by its speeds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Wave {
    /// A shock moving at `speed`.
    Shock {
        /// Shock speed.
        speed: f64,
    },
    /// A rarefaction fan; the head faces the undisturbed state, the tail the star region.
    Rarefaction {
        /// Speed of the fan edge next to the undisturbed state.
        head: f64,
        /// Speed of the fan edge next to the star region.
        tail: f64,
    },
}

impl Wave {
    /// Speeds of the (head, tail); equal for a shock.
    pub fn speeds(&self) -> (f64, f64) {
        match *self {
            Wave::Shock { speed } => (speed, speed),
            Wave::Rarefaction { head, tail } => (head, tail),
        }
    }

    /// Whether this wave is a shock.
    pub fn is_shock(&self) -> bool {
        matches!(self, Wave::Shock { .. })
    }
}

/// Positions of the waves at one time, left to right; for a shock head == tail.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WavePositions {
    /// Left wave edge next to the undisturbed left state.
    pub left_head: f64,
    /// Left wave edge next to the left star region.
    pub left_tail: f64,
    /// Contact discontinuity.
    pub contact: f64,
    /// Right wave edge next to the right star region.
    pub right_tail: f64,
    /// Right wave edge next to the undisturbed right state.
    pub right_head: f64,
}

/// Why [`solve`] produced no solution.
#[derive(Debug, Error)]
pub enum RiemannError {
    /// An input state or gas is not physical or not finite.
    #[error("invalid {side} state: {what}")]
    InvalidState {
        /// `"left"` or `"right"`.
        side: &'static str,
        /// Which quantity is wrong and why.
        what: String,
    },
    /// The initial interface position is not finite.
    #[error("invalid interface position x0 = {x0}: it must be finite")]
    InvalidPosition {
        /// The offending position.
        x0: f64,
    },
    /// No star state with `p + p_ref > 0` on both sides exists: `u_R - u_L` is at least
    /// the critical value. Also reported just below the critical value when the star state
    /// is a vacuum to double precision (`p + p_ref` within `f64::MIN_POSITIVE` of zero, or
    /// a star density that underflows).
    #[error(
        "cavitation: the two states separate too fast and a vacuum forms \
         (u_R - u_L = {velocity_difference}, critical velocity difference {critical})"
    )]
    Cavitation {
        /// `u_R - u_L` of the input.
        velocity_difference: f64,
        /// The `u_R - u_L` at and above which a vacuum forms.
        critical: f64,
    },
    /// The star-pressure iteration failed.
    #[error("the star-pressure iteration did not converge after {iterations} iterations")]
    NoConvergence {
        /// Iterations performed.
        iterations: usize,
    },
}

/// One validated side of the problem with its derived quantities.
#[derive(Clone, Copy, Debug)]
struct Side {
    rho: f64,
    u: f64,
    p: f64,
    gas: Gas,
    /// `p + p_ref`.
    shifted: f64,
    /// Sound speed.
    c: f64,
}

impl Side {
    fn new(state: Primitive, gas: Gas, side: &'static str) -> Result<Self, RiemannError> {
        let invalid = |what: String| Err(RiemannError::InvalidState { side, what });
        let finite = [
            ("density rho", state.rho),
            ("velocity u", state.u),
            ("pressure p", state.p),
            ("gamma", gas.gamma),
            ("p_ref", gas.p_ref),
        ];
        for (name, value) in finite {
            if !value.is_finite() {
                return invalid(format!("{name} = {value} is not finite"));
            }
        }
        if state.rho <= 0.0 {
            return invalid(format!("density rho = {} must be positive", state.rho));
        }
        if gas.gamma <= 1.0 {
            return invalid(format!("gamma = {} must exceed 1", gas.gamma));
        }
        let shifted = state.p + gas.p_ref;
        if !(shifted > 0.0 && shifted.is_finite()) {
            return invalid(format!(
                "p + p_ref = {} + {} = {shifted} must be positive and finite",
                state.p, gas.p_ref
            ));
        }
        let c = gas.sound_speed(state.rho, state.p);
        if !(c > 0.0 && c.is_finite()) {
            return invalid(format!("sound speed {c} is not positive and finite"));
        }
        Ok(Self {
            rho: state.rho,
            u: state.u,
            p: state.p,
            gas,
            shifted,
            c,
        })
    }

    /// Toro's `f_K`, the velocity change across this side's wave, and its logarithmic
    /// derivative `x df_K/dx`, for this side's shifted star pressure `x = p* + p_ref >= 0`.
    /// Working with `x` rather than `p*` keeps near-vacuum states accurate where `|p_ref|`
    /// dwarfs `x`; the logarithmic derivative stays finite there, `df_K/dx` does not.
    fn velocity_change(&self, x: f64) -> (f64, f64) {
        let g = self.gas.gamma;
        let dp = x - self.shifted;
        if dp > 0.0 {
            let a = 2.0 / ((g + 1.0) * self.rho);
            let b = (g - 1.0) / (g + 1.0) * self.shifted;
            let denom = x + b;
            let q = (a / denom).sqrt();
            (dp * q, x * q * (1.0 - 0.5 * dp / denom))
        } else {
            // exp_m1 keeps weak rarefactions accurate where (x/P)^z - 1 would cancel.
            let z = (g - 1.0) / (2.0 * g);
            let power_m1 = (z * self.log_ratio(x)).exp_m1();
            let f = 2.0 * self.c / (g - 1.0) * power_m1;
            // x / (rho c) (x/P)^(-(g+1)/(2g)) = (c/g) (x/P)^z.
            (f, self.c / g * (1.0 + power_m1))
        }
    }

    /// `ln(x / (p + p_ref))` for a shifted pressure `x <= p + p_ref`. Near `x = p + p_ref`
    /// the difference is exact and ln_1p keeps its digits; near a vacuum that difference
    /// has lost `x` entirely and `x / (p + p_ref)` may be subnormal, so take logarithms
    /// separately.
    fn log_ratio(&self, x: f64) -> f64 {
        if x > 0.5 * self.shifted {
            ((x - self.shifted) / self.shifted).ln_1p()
        } else {
            x.ln() - self.shifted.ln()
        }
    }

    /// The wave and star density for a star state with shifted pressure
    /// `shifted_star` and velocity `u_star`; `sign` is -1 for the left side, +1 for the right.
    fn star(&self, shifted_star: f64, u_star: f64, sign: f64) -> (Wave, f64) {
        let g = self.gas.gamma;
        if shifted_star > self.shifted {
            let ratio = shifted_star / self.shifted;
            let mu = (g - 1.0) / (g + 1.0);
            let rho_star = self.rho * (ratio + mu) / (mu * ratio + 1.0);
            let mach = ((g + 1.0) / (2.0 * g) * ratio + (g - 1.0) / (2.0 * g)).sqrt();
            let speed = self.u + sign * self.c * mach;
            (Wave::Shock { speed }, rho_star)
        } else {
            let log_ratio = self.log_ratio(shifted_star);
            let rho_star = self.rho * (log_ratio / g).exp();
            let c_star = self.c * ((g - 1.0) / (2.0 * g) * log_ratio).exp();
            let wave = Wave::Rarefaction {
                head: self.u + sign * self.c,
                tail: u_star + sign * c_star,
            };
            (wave, rho_star)
        }
    }

    /// The state inside this side's rarefaction fan at `xi`; `sign` as in [`Side::star`].
    fn fan(&self, xi: f64, sign: f64) -> Sample {
        let g = self.gas.gamma;
        let w = 2.0 / (g + 1.0) - sign * (g - 1.0) / ((g + 1.0) * self.c) * (self.u - xi);
        let rho = self.rho * w.powf(2.0 / (g - 1.0));
        let u = 2.0 / (g + 1.0) * (-sign * self.c + 0.5 * (g - 1.0) * self.u + xi);
        let p = self.shifted * w.powf(2.0 * g / (g - 1.0)) - self.gas.p_ref;
        sample_of(self.gas, rho, u, p)
    }
}

fn sample_of(gas: Gas, rho: f64, u: f64, p: f64) -> Sample {
    Sample {
        rho,
        u,
        p,
        e: gas.internal_energy(rho, p),
    }
}

/// The star-pressure equation `f_L + f_R + u_R - u_L = 0`, posed in terms of the height
/// `q = p - p_min` above the lowest admissible pressure `p_min = max(-p_ref_L, -p_ref_R)`,
/// so that each side's shifted pressure is `q + offset` without cancellation.
struct PressureEquation<'a> {
    left: &'a Side,
    right: &'a Side,
    du: f64,
    p_min: f64,
    /// `p_ref + p_min` per side (>= 0).
    left_offset: f64,
    right_offset: f64,
}

impl<'a> PressureEquation<'a> {
    fn new(left: &'a Side, right: &'a Side, du: f64) -> Self {
        let p_min = (-left.gas.p_ref).max(-right.gas.p_ref);
        Self {
            left,
            right,
            du,
            p_min,
            left_offset: left.gas.p_ref + p_min,
            right_offset: right.gas.p_ref + p_min,
        }
    }

    /// `f_L`, `f_R` and `q dF/dq` (`F = f_L + f_R + du`) at height `q`.
    fn sides(&self, q: f64) -> (f64, f64, f64) {
        let (xl, xr) = (q + self.left_offset, q + self.right_offset);
        let (fl, gl) = self.left.velocity_change(xl);
        let (fr, gr) = self.right.velocity_change(xr);
        // q/x is exactly 1 on a side with zero offset, and never exceeds 1.
        let slope = |g: f64, x: f64| if x > 0.0 { g * (q / x) } else { g };
        (fl, fr, slope(gl, xl) + slope(gr, xr))
    }

    /// The pressure function at height `q`.
    fn value(&self, q: f64) -> f64 {
        let (fl, fr, _) = self.sides(q);
        fl + fr + self.du
    }

    /// Finds the root height `q` and the number of iterations used.
    ///
    /// The function is increasing, negative at `q = 0`, concave in `q` and convex in
    /// `ln q` (each side's `x f_K'(x)` is nondecreasing). So from any point the Newton step
    /// in `q` lands at or below the root and the Newton step in `ln q` at or above it: each
    /// iteration moves to the geometric mean of the two, clipped to the bracket known so
    /// far. Near the root both steps are second order, so convergence stays quadratic; far
    /// from it this is a bisection in `ln q`, which copes with the near-vacuum regime where
    /// the function behaves like `q^((gamma-1)/(2 gamma))` over hundreds of decades.
    fn solve(&self) -> Result<(f64, usize), RiemannError> {
        let (mut lo, mut hi) = (0.0, f64::INFINITY);
        let mut q = self.initial_guess(&mut lo, &mut hi);
        for iteration in 1..=MAX_ITERATIONS {
            let (fl, fr, slope) = self.sides(q);
            let f = fl + fr + self.du;
            if !f.is_finite() {
                return Err(RiemannError::NoConvergence {
                    iterations: iteration,
                });
            }
            // A residual at the rounding level of its own terms cannot be improved on.
            if f.abs() <= 4.0 * f64::EPSILON * (fl.abs() + fr.abs() + self.du.abs()) {
                return self.accept(q, iteration);
            }
            if f < 0.0 {
                lo = q;
            } else {
                hi = q;
            }
            // Newton in q and in ln q, both as multiples of q; the exponent is clamped so
            // that exp cannot overflow, an underflow to 0 is handled below.
            let step = f / slope;
            let below = q * (1.0 - step);
            let above = q * (-step).min(700.0).exp();
            if lo == 0.0 && (above.is_nan() || above < VACUUM_HEIGHT) {
                // The root may lie below the smallest normal height, where the star state
                // is a vacuum to double precision: probe there.
                if self.value(VACUUM_HEIGHT) >= 0.0 {
                    return Err(self.cavitation());
                }
                lo = VACUUM_HEIGHT;
            }
            if step.abs() <= TOLERANCE {
                return self.accept(q, iteration);
            }
            if (above - below).abs() <= TOLERANCE * below {
                // The two steps agree, so each is within rounding of the root.
                // (max/min rather than clamp, which would panic if rounding crossed lo, hi.)
                return self.accept(below.max(lo).min(hi), iteration);
            }
            let inside = |x: f64| x > lo && x < hi;
            let lower = if inside(below) { below } else { lo };
            let upper = if inside(above) { above } else { hi };
            let next = if !upper.is_finite() {
                // Nothing above the root is known yet, and the q-step cannot overshoot;
                // expand if it stalls.
                if lower > q { lower } else { 2.0 * q }
            } else if lower > 0.0 {
                lower.sqrt() * upper.sqrt()
            } else {
                upper
            };
            let next = if inside(next) {
                next
            } else if !hi.is_finite() {
                2.0 * q
            } else if lo > 0.0 && hi > 4.0 * lo {
                lo.sqrt() * hi.sqrt()
            } else {
                0.5 * (lo + hi)
            };
            let converged = (next - q).abs() <= TOLERANCE * next
                || (hi.is_finite() && hi - lo <= TOLERANCE * hi);
            if converged {
                return self.accept(next, iteration);
            }
            q = next;
        }
        Err(RiemannError::NoConvergence {
            iterations: MAX_ITERATIONS,
        })
    }

    /// Accepts a root height unless it is a vacuum to double precision.
    fn accept(&self, q: f64, iterations: usize) -> Result<(f64, usize), RiemannError> {
        if q >= VACUUM_HEIGHT {
            Ok((q, iterations))
        } else {
            Err(self.cavitation())
        }
    }

    /// The error for a star state at (or, to double precision, indistinguishable from) a
    /// vacuum.
    fn cavitation(&self) -> RiemannError {
        let (fl, fr, _) = self.sides(0.0);
        RiemannError::Cavitation {
            velocity_difference: self.du,
            critical: -(fl + fr),
        }
    }

    /// A starting height, narrowing the bracket `(lo, hi)` on the way.
    ///
    /// If the root lies below both initial pressures, both waves are rarefactions and the
    /// function is close to linear in `q^z`, `z = (gamma-1)/(2 gamma)` of the side that
    /// reaches `p + p_ref = 0` first (exactly so for equal ideal gases: this is Toro's
    /// two-rarefaction guess), so interpolate in that. Otherwise take the acoustic
    /// (impedance-weighted) estimate, which suits very different impedances such as liquid
    /// against gas, or a multiple of the bracket's lower end when it lies outside.
    fn initial_guess(&self, lo: &mut f64, hi: &mut f64) -> f64 {
        let (l, r) = (self.left, self.right);
        let q_low = l.p.min(r.p) - self.p_min;
        if q_low > 0.0 {
            let f_low = self.value(q_low);
            if f_low >= 0.0 {
                *hi = q_low;
                let exponent = |s: &Side| (s.gas.gamma - 1.0) / (2.0 * s.gas.gamma);
                let z = if self.left_offset <= self.right_offset {
                    exponent(l)
                } else {
                    exponent(r)
                };
                let f_zero = self.value(0.0);
                let q = q_low * (-f_zero / (f_low - f_zero)).powf(1.0 / z);
                // Underflow or rounding could put it on or outside the bracket's ends.
                let q = q.max(VACUUM_HEIGHT);
                return if q < q_low { q } else { 0.5 * q_low };
            }
            *lo = q_low;
        }
        let zl = l.rho * l.c;
        let zr = r.rho * r.c;
        let acoustic = (zr * l.p + zl * r.p - zl * zr * self.du) / (zl + zr);
        let q = acoustic - self.p_min;
        if q > *lo && q.is_finite() {
            q
        } else if *lo > 0.0 {
            4.0 * *lo
        } else {
            // At least one side has p > p_min, so this is positive.
            l.p.max(r.p) - self.p_min
        }
    }
}

/// The exact solution of one Riemann problem, self-similar in `(x - x0) / t`.
#[derive(Clone, Debug)]
pub struct RiemannSolution {
    /// Initial state for `x < x0`.
    pub left: Primitive,
    /// Initial state for `x >= x0`.
    pub right: Primitive,
    /// Gas left of the contact.
    pub left_gas: Gas,
    /// Gas right of the contact.
    pub right_gas: Gas,
    /// Initial interface position.
    pub x0: f64,
    /// Pressure in the star region (both sides of the contact).
    pub p_star: f64,
    /// Velocity in the star region, i.e. the contact speed.
    pub u_star: f64,
    /// Density between the left wave and the contact.
    pub rho_star_left: f64,
    /// Density between the contact and the right wave.
    pub rho_star_right: f64,
    /// The left-facing wave.
    pub left_wave: Wave,
    /// The right-facing wave.
    pub right_wave: Wave,
    left_side: Side,
    right_side: Side,
    /// `p_star - max(-p_ref_L, -p_ref_R)`, kept because `p_star` itself may have lost it.
    star_height: f64,
    iterations: usize,
}

/// Solves the Riemann problem with `left` (and `left_gas`) for `x < x0` and `right` (and
/// `right_gas`) for `x >= x0` at `t = 0`.
///
/// Fails on non-finite or unphysical input, when a vacuum would form, or if the star
/// pressure iteration fails.
pub fn solve(
    left: Primitive,
    left_gas: Gas,
    right: Primitive,
    right_gas: Gas,
    x0: f64,
) -> Result<RiemannSolution, RiemannError> {
    let l = Side::new(left, left_gas, "left")?;
    let r = Side::new(right, right_gas, "right")?;
    if !x0.is_finite() {
        return Err(RiemannError::InvalidPosition { x0 });
    }
    let du = r.u - l.u;
    if !du.is_finite() {
        return Err(RiemannError::InvalidState {
            side: "right",
            what: format!("velocity difference u_R - u_L = {du} is not finite"),
        });
    }

    let equation = PressureEquation::new(&l, &r, du);
    // The pressure function increases with p, so a root above p_min exists exactly when it
    // is negative at p_min.
    let (fl_min, fr_min, _) = equation.sides(0.0);
    let f_min = fl_min + fr_min + du;
    if f_min.is_nan() {
        return Err(RiemannError::NoConvergence { iterations: 0 });
    }
    if f_min >= 0.0 {
        return Err(equation.cavitation());
    }
    let (q, iterations) = equation.solve()?;

    let (shifted_left, shifted_right) = (q + equation.left_offset, q + equation.right_offset);
    let p_star = equation.p_min + q;
    let (fl, fr, _) = equation.sides(q);
    let u_star = 0.5 * (l.u + r.u) + 0.5 * (fr - fl);
    let (left_wave, rho_star_left) = l.star(shifted_left, u_star, -1.0);
    let (right_wave, rho_star_right) = r.star(shifted_right, u_star, 1.0);

    let finite = [p_star, u_star, rho_star_left, rho_star_right]
        .into_iter()
        .chain([left_wave.speeds().0, left_wave.speeds().1])
        .chain([right_wave.speeds().0, right_wave.speeds().1])
        .all(f64::is_finite);
    if !finite {
        return Err(RiemannError::NoConvergence { iterations });
    }
    if !(rho_star_left > 0.0 && rho_star_right > 0.0) {
        // A star density that underflows to zero is a vacuum to double precision.
        return Err(equation.cavitation());
    }

    Ok(RiemannSolution {
        left,
        right,
        left_gas,
        right_gas,
        x0,
        p_star,
        u_star,
        rho_star_left,
        rho_star_right,
        left_wave,
        right_wave,
        left_side: l,
        right_side: r,
        star_height: q,
        iterations,
    })
}

impl RiemannSolution {
    /// The solution at similarity coordinate `xi = (x - x0) / t`. Points with `xi < u_star`
    /// belong to the left gas, the contact itself to the right gas.
    pub fn sample_xi(&self, xi: f64) -> Sample {
        if xi < self.u_star {
            let side = &self.left_side;
            let star = sample_of(side.gas, self.rho_star_left, self.u_star, self.p_star);
            match self.left_wave {
                Wave::Shock { speed } if xi < speed => self.initial_left(),
                Wave::Shock { .. } => star,
                Wave::Rarefaction { head, .. } if xi < head => self.initial_left(),
                Wave::Rarefaction { tail, .. } if xi < tail => side.fan(xi, -1.0),
                Wave::Rarefaction { .. } => star,
            }
        } else {
            let side = &self.right_side;
            let star = sample_of(side.gas, self.rho_star_right, self.u_star, self.p_star);
            match self.right_wave {
                Wave::Shock { speed } if xi > speed => self.initial_right(),
                Wave::Shock { .. } => star,
                Wave::Rarefaction { head, .. } if xi > head => self.initial_right(),
                Wave::Rarefaction { tail, .. } if xi > tail => side.fan(xi, 1.0),
                Wave::Rarefaction { .. } => star,
            }
        }
    }

    /// The solution at position `x` and time `t`. For `t <= 0` (or NaN) this is the initial
    /// state: left for `x < x0`, right otherwise.
    pub fn sample(&self, x: f64, t: f64) -> Sample {
        if t > 0.0 {
            self.sample_xi((x - self.x0) / t)
        } else if x < self.x0 {
            self.initial_left()
        } else {
            self.initial_right()
        }
    }

    fn initial_left(&self) -> Sample {
        sample_of(self.left_gas, self.left.rho, self.left.u, self.left.p)
    }

    fn initial_right(&self) -> Sample {
        sample_of(self.right_gas, self.right.rho, self.right.u, self.right.p)
    }

    /// Speed of the contact discontinuity (= `u_star`).
    pub fn contact_speed(&self) -> f64 {
        self.u_star
    }

    /// Sound speed of the initial left state.
    pub fn left_sound_speed(&self) -> f64 {
        self.left_side.c
    }

    /// Sound speed of the initial right state.
    pub fn right_sound_speed(&self) -> f64 {
        self.right_side.c
    }

    /// Newton/bisection iterations used for the star pressure.
    pub fn iterations(&self) -> usize {
        self.iterations
    }

    /// Toro's pressure function `f_L(p) + f_R(p) + u_R - u_L`, whose root is `p_star`; NaN
    /// below the admissible pressure `max(-p_ref_L, -p_ref_R)`.
    pub fn pressure_function(&self, p: f64) -> f64 {
        let (fl, _) = self.left_side.velocity_change(p + self.left_gas.p_ref);
        let (fr, _) = self.right_side.velocity_change(p + self.right_gas.p_ref);
        fl + fr + (self.right_side.u - self.left_side.u)
    }

    /// The pressure function at the star pressure: zero up to rounding. Evaluated from the
    /// star pressure's height above `max(-p_ref_L, -p_ref_R)`, which is exact where
    /// `p_star + p_ref` alone would round away a near-vacuum star state.
    pub fn star_region_pressure_residual(&self) -> f64 {
        let du = self.right_side.u - self.left_side.u;
        PressureEquation::new(&self.left_side, &self.right_side, du).value(self.star_height)
    }

    /// Positions at time t of: the left wave (shock position, or rarefaction head and tail),
    /// the contact, the right wave.
    pub fn wave_positions(&self, t: f64) -> WavePositions {
        let (lh, lt) = self.left_wave.speeds();
        let (rh, rt) = self.right_wave.speeds();
        WavePositions {
            left_head: self.x0 + lh * t,
            left_tail: self.x0 + lt * t,
            contact: self.x0 + self.u_star * t,
            right_tail: self.x0 + rt * t,
            right_head: self.x0 + rh * t,
        }
    }

    /// The earliest time at which any wave reaches x_min (moving left) or x_max (moving
    /// right); f64::INFINITY if never. Past it an unbounded Riemann solution no longer
    /// describes a bounded tube. Zero-strength waves count too (their characteristics carry
    /// reflections all the same); 0 if `x0` is not strictly inside `(x_min, x_max)`.
    pub fn time_to_reach_bounds(&self, x_min: f64, x_max: f64) -> f64 {
        if !(x_min < self.x0 && self.x0 < x_max) {
            return 0.0;
        }
        let (lh, lt) = self.left_wave.speeds();
        let (rh, rt) = self.right_wave.speeds();
        [lh, lt, self.u_star, rt, rh]
            .into_iter()
            .map(|s| {
                if s < 0.0 {
                    (self.x0 - x_min) / -s
                } else if s > 0.0 {
                    (x_max - self.x0) / s
                } else {
                    f64::INFINITY
                }
            })
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const AIR: Gas = Gas::ideal(1.4);

    fn prim(rho: f64, u: f64, p: f64) -> Primitive {
        Primitive::new(rho, u, p)
    }

    fn rel_err(a: f64, b: f64) -> f64 {
        let scale = a.abs().max(b.abs());
        if scale == 0.0 {
            0.0
        } else {
            (a - b).abs() / scale
        }
    }

    #[track_caller]
    fn assert_rel(a: f64, b: f64, tol: f64, what: &str) {
        assert!(
            rel_err(a, b) <= tol,
            "{what}: {a} vs {b} (relative error {:e} > {tol:e})",
            rel_err(a, b)
        );
    }

    /// Compares with a published value to within 3 units in its last printed place. Tests
    /// 1-4 agree to within half a unit, but Toro's test 5 row is looser: p* = 1691.64696
    /// is printed 1691.64 (truncated), and u* = 8.689774 is printed 8.68975 (2.4 units),
    /// plausibly because that test's initial data are themselves the rounded star states of
    /// tests 3 and 4.
    #[track_caller]
    fn assert_printed(value: f64, printed: &str, what: &str) {
        let expected: f64 = printed.parse().unwrap();
        let decimals = printed.split('.').nth(1).map_or(0, str::len) as i32;
        let unit = 10f64.powi(-decimals);
        assert!(
            (value - expected).abs() <= 3.0 * unit,
            "{what}: {value} vs published {printed}"
        );
    }

    fn liquid_gas() -> RiemannSolution {
        solve(
            prim(1000.0, 0.0, 1e9),
            Gas::new(4.4, 6e8),
            prim(50.0, 0.0, 1e7),
            AIR,
            0.5,
        )
        .unwrap()
    }

    /// Rankine-Hugoniot mass, momentum and energy fluxes in the shock frame.
    #[track_caller]
    fn check_rankine_hugoniot(gas: Gas, pre: Primitive, post: Primitive, speed: f64) {
        let flux = |s: Primitive| {
            let w = s.u - speed;
            let m = s.rho * w;
            let h = gas.internal_energy(s.rho, s.p) + s.p / s.rho;
            (m, m * w + s.p, m * (h + 0.5 * w * w))
        };
        let (m0, i0, e0) = flux(pre);
        let (m1, i1, e1) = flux(post);
        assert_rel(m0, m1, 1e-10, "RH mass flux");
        assert_rel(i0, i1, 1e-10, "RH momentum flux");
        assert_rel(e0, e1, 1e-10, "RH energy flux");
        // A real shock compresses.
        assert!(post.rho > pre.rho && post.p > pre.p);
    }

    /// Isentrope and Riemann invariant through a fan, and the isentrope in its star region.
    #[track_caller]
    fn check_rarefaction(sol: &RiemannSolution, left: bool) {
        let (wave, state, gas, rho_star) = if left {
            (sol.left_wave, sol.left, sol.left_gas, sol.rho_star_left)
        } else {
            (sol.right_wave, sol.right, sol.right_gas, sol.rho_star_right)
        };
        let Wave::Rarefaction { head, tail } = wave else {
            panic!("expected a rarefaction, got {wave:?}");
        };
        let g = gas.gamma;
        // The invariant carried through a left fan is u + 2c/(g-1), through a right one u - 2c/(g-1).
        let sign = if left { 1.0 } else { -1.0 };
        let invariant = |s: Sample| s.u + sign * 2.0 * gas.sound_speed(s.rho, s.p) / (g - 1.0);
        let s0 = gas.isentrope(state.rho, state.p);
        let j0 = state.u + sign * 2.0 * gas.sound_speed(state.rho, state.p) / (g - 1.0);
        for k in 1..10 {
            let xi = head + (tail - head) * k as f64 / 10.0;
            let s = sol.sample_xi(xi);
            assert_rel(gas.isentrope(s.rho, s.p), s0, 1e-10, "fan isentrope");
            assert_rel(invariant(s), j0, 1e-10, "fan Riemann invariant");
            // A fan is made of characteristics u -+ c = xi.
            let c = gas.sound_speed(s.rho, s.p);
            assert_rel(s.u - sign * c, xi, 1e-10, "fan characteristic");
            assert_rel(s.e, gas.internal_energy(s.rho, s.p), 1e-15, "fan energy");
        }
        assert_rel(
            gas.isentrope(rho_star, sol.p_star),
            s0,
            1e-10,
            "star isentrope",
        );
        let xi_star = 0.5 * (tail + sol.u_star);
        let s = sol.sample_xi(xi_star);
        assert_eq!((s.rho, s.u, s.p), (rho_star, sol.u_star, sol.p_star));
    }

    #[track_caller]
    fn check_contact(sol: &RiemannSolution) {
        let d = 1e-9 * sol.u_star.abs().max(1.0);
        let l = sol.sample_xi(sol.u_star - d);
        let r = sol.sample_xi(sol.u_star + d);
        assert_eq!(l.p, r.p, "pressure continuous across the contact");
        assert_eq!(l.u, r.u, "velocity continuous across the contact");
        assert_eq!(l.rho, sol.rho_star_left);
        assert_eq!(r.rho, sol.rho_star_right);
        assert_eq!(l.e, sol.left_gas.internal_energy(l.rho, l.p));
        assert_eq!(r.e, sol.right_gas.internal_energy(r.rho, r.p));
    }

    #[test]
    fn toro_published_star_states() {
        // Toro, Tables 4.2 (initial data) and 4.3 (exact star values).
        let cases = [
            (
                prim(1.0, 0.0, 1.0),
                prim(0.125, 0.0, 0.1),
                ["0.30313", "0.92745", "0.42632", "0.26557"],
            ),
            (
                prim(1.0, -2.0, 0.4),
                prim(1.0, 2.0, 0.4),
                ["0.00189", "0.00000", "0.02185", "0.02185"],
            ),
            (
                prim(1.0, 0.0, 1000.0),
                prim(1.0, 0.0, 0.01),
                ["460.894", "19.5975", "0.57506", "5.99924"],
            ),
            (
                prim(1.0, 0.0, 0.01),
                prim(1.0, 0.0, 100.0),
                ["46.0950", "-6.19633", "5.99242", "0.57511"],
            ),
            (
                prim(5.99924, 19.5975, 460.894),
                prim(5.99242, -6.19633, 46.0950),
                ["1691.64", "8.68975", "14.2823", "31.0426"],
            ),
        ];
        for (i, (l, r, expected)) in cases.into_iter().enumerate() {
            let sol = solve(l, AIR, r, AIR, 0.5).unwrap();
            let got = [
                sol.p_star,
                sol.u_star,
                sol.rho_star_left,
                sol.rho_star_right,
            ];
            let names = ["p*", "u*", "rho*L", "rho*R"];
            for ((value, printed), name) in got.into_iter().zip(expected).zip(names) {
                assert_printed(value, printed, &format!("Toro test {} {name}", i + 1));
            }
            assert!(sol.star_region_pressure_residual().abs() < 1e-12 * sol.p_star.max(1.0));
            assert!(sol.iterations() <= 20, "iterations {}", sol.iterations());
        }
        // Expected wave types: 1 R-S, 2 R-R, 3 R-S, 4 S-R, 5 S-S.
        let kinds: Vec<(bool, bool)> = [
            (prim(1.0, 0.0, 1.0), prim(0.125, 0.0, 0.1)),
            (prim(1.0, -2.0, 0.4), prim(1.0, 2.0, 0.4)),
            (prim(1.0, 0.0, 1000.0), prim(1.0, 0.0, 0.01)),
            (prim(1.0, 0.0, 0.01), prim(1.0, 0.0, 100.0)),
            (
                prim(5.99924, 19.5975, 460.894),
                prim(5.99242, -6.19633, 46.0950),
            ),
        ]
        .into_iter()
        .map(|(l, r)| {
            let s = solve(l, AIR, r, AIR, 0.0).unwrap();
            (s.left_wave.is_shock(), s.right_wave.is_shock())
        })
        .collect();
        assert_eq!(
            kinds,
            [
                (false, true),
                (false, false),
                (false, true),
                (true, false),
                (true, true)
            ]
        );
    }

    #[test]
    fn liquid_gas_tube() {
        let sol = liquid_gas();
        assert!(!sol.left_wave.is_shock() && sol.right_wave.is_shock());
        let c_liquid = (4.4f64 * (1e9 + 6e8) / 1000.0).sqrt();
        assert!((c_liquid - 2653.0).abs() < 1.0);
        assert!((sol.left_sound_speed() - 2653.0).abs() < 1.0);
        assert_eq!(sol.left_wave.speeds().0, -sol.left_sound_speed());

        let Wave::Shock { speed } = sol.right_wave else {
            unreachable!()
        };
        let post = prim(sol.rho_star_right, sol.u_star, sol.p_star);
        check_rankine_hugoniot(sol.right_gas, sol.right, post, speed);
        check_rarefaction(&sol, true);
        check_contact(&sol);
        assert!(sol.star_region_pressure_residual().abs() < 1e-12 * sol.u_star.abs());
    }

    #[test]
    fn stiffened_left_shock_right_rarefaction() {
        // Low-pressure water hit by a high-pressure stiffened medium, p_ref on both sides.
        let water = Gas::new(4.4, 6e8);
        let other = Gas::new(3.0, 3e8);
        let sol = solve(
            prim(1000.0, 0.0, 1e5),
            water,
            prim(1200.0, 0.0, 2e9),
            other,
            0.0,
        )
        .unwrap();
        assert!(sol.left_wave.is_shock() && !sol.right_wave.is_shock());
        let Wave::Shock { speed } = sol.left_wave else {
            unreachable!()
        };
        let post = prim(sol.rho_star_left, sol.u_star, sol.p_star);
        check_rankine_hugoniot(water, sol.left, post, speed);
        check_rarefaction(&sol, false);
        check_contact(&sol);
    }

    #[test]
    fn stiffened_two_shocks_and_two_rarefactions() {
        let water = Gas::new(4.4, 6e8);
        let other = Gas::new(2.5, 1e8);
        // Colliding: two shocks.
        let sol = solve(
            prim(1000.0, 100.0, 1e6),
            water,
            prim(800.0, -100.0, 5e6),
            other,
            0.0,
        )
        .unwrap();
        let (Wave::Shock { speed: sl }, Wave::Shock { speed: sr }) =
            (sol.left_wave, sol.right_wave)
        else {
            panic!("expected two shocks: {sol:?}")
        };
        check_rankine_hugoniot(
            water,
            sol.left,
            prim(sol.rho_star_left, sol.u_star, sol.p_star),
            sl,
        );
        check_rankine_hugoniot(
            other,
            sol.right,
            prim(sol.rho_star_right, sol.u_star, sol.p_star),
            sr,
        );
        check_contact(&sol);
        // Separating: two rarefactions, the star pressure going into tension (p* < 0).
        let sol = solve(
            prim(1000.0, -100.0, 1e6),
            water,
            prim(800.0, 100.0, 5e6),
            other,
            0.0,
        )
        .unwrap();
        assert!(sol.p_star < 0.0 && sol.p_star > -1e8, "p* = {}", sol.p_star);
        check_rarefaction(&sol, true);
        check_rarefaction(&sol, false);
        check_contact(&sol);
    }

    #[test]
    fn sampling_regions_toro_test_1() {
        let sol = solve(prim(1.0, 0.0, 1.0), AIR, prim(0.125, 0.0, 0.1), AIR, 0.5).unwrap();
        let t = 0.25;
        let pos = sol.wave_positions(t);
        // Toro test 1: head -1.18322, tail -0.07027, contact 0.92745, shock 1.75216.
        assert_rel(pos.left_head, 0.5 - 1.18322 * t, 1e-5, "head");
        assert_rel(pos.left_tail, 0.5 - 0.07027 * t, 1e-4, "tail");
        assert_rel(pos.contact, 0.5 + 0.92745 * t, 1e-5, "contact");
        assert_rel(pos.right_head, 0.5 + 1.75216 * t, 1e-5, "shock");
        assert_eq!(pos.right_head, pos.right_tail);

        let at = |x: f64| sol.sample(x, t);
        let l = at(0.5 * pos.left_head);
        assert_eq!((l.rho, l.u, l.p), (1.0, 0.0, 1.0));
        assert_rel(l.e, 1.0 / 0.4, 1e-15, "left e");
        let fan = at(0.5 * (pos.left_head + pos.left_tail));
        assert!(fan.rho < 1.0 && fan.rho > sol.rho_star_left && fan.u > 0.0 && fan.u < sol.u_star);
        let ls = at(0.5 * (pos.left_tail + pos.contact));
        assert_eq!(
            (ls.rho, ls.u, ls.p),
            (sol.rho_star_left, sol.u_star, sol.p_star)
        );
        let rs = at(0.5 * (pos.contact + pos.right_tail));
        assert_eq!(
            (rs.rho, rs.u, rs.p),
            (sol.rho_star_right, sol.u_star, sol.p_star)
        );
        let r = at(0.5 * (pos.right_head + 1.0));
        assert_eq!((r.rho, r.u, r.p), (0.125, 0.0, 0.1));
        check_rarefaction(&sol, true);

        // The fan meets the neighbouring states continuously at its edges.
        let Wave::Rarefaction { head, tail } = sol.left_wave else {
            unreachable!()
        };
        let close = |a: Sample, b: Sample, what: &str| {
            for (x, y) in [(a.rho, b.rho), (a.u, b.u), (a.p, b.p), (a.e, b.e)] {
                assert!(
                    (x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(1.0),
                    "{what}: {a:?} vs {b:?}"
                );
            }
        };
        let fan_at = |xi| sol.left_side.fan(xi, -1.0);
        let left = sol.sample_xi(head - 1e-13);
        let star = sol.sample_xi(tail + 1e-13);
        close(fan_at(head), left, "fan head");
        close(fan_at(tail), star, "fan tail");
        close(sol.sample_xi(head + 1e-13), left, "sampled head");
        close(sol.sample_xi(tail - 1e-13), star, "sampled tail");

        // t = 0 gives the initial data, the interface belonging to the right.
        assert_eq!(sol.sample(0.4999, 0.0).rho, 1.0);
        assert_eq!(sol.sample(0.5, 0.0).rho, 0.125);
        assert_eq!(sol.sample(0.9, 0.0).rho, 0.125);
    }

    #[test]
    fn wave_timing() {
        let gas = Gas::ideal(5.0 / 3.0);
        let sol = solve(prim(1.0, 0.0, 1.0), gas, prim(0.125, 0.0, 0.1), gas, 0.5).unwrap();
        let c_l = (5.0f64 / 3.0).sqrt();
        assert_rel(-sol.left_wave.speeds().0, c_l, 1e-15, "head speed");
        // Shock speed from mass conservation alone, independent of the solver's formula.
        let shock = sol.rho_star_right * sol.u_star / (sol.rho_star_right - 0.125);
        assert_rel(sol.right_wave.speeds().0, shock, 1e-12, "shock speed");
        let expected = (0.5 / c_l).min(0.5 / shock);
        assert_rel(
            sol.time_to_reach_bounds(0.0, 1.0),
            expected,
            1e-12,
            "air-air time",
        );

        let sol = liquid_gas();
        let c_l = (4.4f64 * 1.6e9 / 1000.0).sqrt();
        let t_head = 0.5 / c_l;
        assert!((t_head - 1.88e-4).abs() < 0.01e-4);
        // The gas shock (about 883) is far slower than the liquid's sound speed.
        let t = sol.time_to_reach_bounds(0.0, 1.0);
        assert_rel(
            t,
            0.5 / 2653.0,
            1e-3,
            "liquid-gas time, rounded sound speed",
        );
        assert_rel(t, t_head, 1e-12, "liquid-gas time");
        assert!(sol.wave_positions(t_head).left_head.abs() < 1e-12);
        // In a short gas side the shock arrives first.
        let shock = sol.right_wave.speeds().0;
        assert!(shock > 800.0 && shock < 1000.0, "shock speed {shock}");
        assert_rel(
            sol.time_to_reach_bounds(0.0, 0.6),
            0.1 / shock,
            1e-12,
            "shock first",
        );

        assert_eq!(sol.time_to_reach_bounds(0.6, 1.0), 0.0);
        let at_rest = solve(prim(1.0, 0.0, 1.0), AIR, prim(1.0, 0.0, 1.0), AIR, 0.0).unwrap();
        assert_eq!(at_rest.contact_speed(), 0.0);
        assert_rel(
            at_rest.time_to_reach_bounds(-1.0, 2.0),
            1.0 / 1.4f64.sqrt(),
            1e-14,
            "rest",
        );
    }

    #[test]
    fn errors() {
        let good = prim(1.0, 0.0, 1.0);
        let err = solve(prim(1.0, -20.0, 0.4), AIR, prim(1.0, 20.0, 0.4), AIR, 0.0).unwrap_err();
        match err {
            RiemannError::Cavitation {
                velocity_difference,
                critical,
            } => {
                assert_eq!(velocity_difference, 40.0);
                // Ideal gases: 2 c_L/(g-1) + 2 c_R/(g-1).
                assert_rel(critical, 10.0 * (1.4f64 * 0.4).sqrt(), 1e-14, "critical");
            }
            other => panic!("expected cavitation, got {other:?}"),
        }
        assert!(err_message_mentions_vacuum(
            prim(1.0, -20.0, 0.4),
            prim(1.0, 20.0, 0.4)
        ));
        // Just below the critical difference a (near-vacuum) solution still exists.
        let crit = 10.0 * (1.4f64 * 0.4).sqrt();
        let u = 0.5 * crit * (1.0 - 1e-6);
        let sol = solve(prim(1.0, -u, 0.4), AIR, prim(1.0, u, 0.4), AIR, 0.0).unwrap();
        // Two equal rarefactions: (p*/p)^((g-1)/(2g)) = 1 - (u_R - u_L)/critical exactly.
        let exact = 0.4 * (1.0 - 2.0 * u / crit).powf(7.0);
        assert_rel(sol.p_star, exact, 1e-8, "near-vacuum p*");
        assert!(sol.p_star > 0.0 && sol.p_star < 1e-40);
        // Stiffened: the liquid side reaches p = -p_ref first only if its p_ref is the smaller.
        let water = Gas::new(4.4, 6e8);
        assert!(matches!(
            solve(
                prim(1000.0, -1e4, 1e5),
                water,
                prim(1.0, 1e4, 1e5),
                AIR,
                0.0
            ),
            Err(RiemannError::Cavitation { .. })
        ));

        let invalid = |l: Primitive, lg: Gas, r: Primitive, rg: Gas| -> &'static str {
            match solve(l, lg, r, rg, 0.0) {
                Err(RiemannError::InvalidState { side, .. }) => side,
                other => panic!("expected InvalidState, got {other:?}"),
            }
        };
        assert_eq!(invalid(prim(0.0, 0.0, 1.0), AIR, good, AIR), "left");
        assert_eq!(invalid(good, AIR, prim(-1.0, 0.0, 1.0), AIR), "right");
        assert_eq!(invalid(good, Gas::ideal(1.0), good, AIR), "left");
        assert_eq!(invalid(good, AIR, good, Gas::ideal(0.5)), "right");
        assert_eq!(invalid(prim(1.0, 0.0, -1.0), AIR, good, AIR), "left");
        assert_eq!(invalid(good, AIR, prim(1.0, 0.0, -6e8), water), "right");
        assert_eq!(invalid(good, AIR, prim(1.0, 0.0, 0.0), AIR), "right");
        let nan = f64::NAN;
        assert_eq!(invalid(prim(nan, 0.0, 1.0), AIR, good, AIR), "left");
        assert_eq!(invalid(prim(1.0, nan, 1.0), AIR, good, AIR), "left");
        assert_eq!(invalid(good, AIR, prim(1.0, 0.0, nan), AIR), "right");
        assert_eq!(invalid(good, Gas::ideal(nan), good, AIR), "left");
        assert_eq!(invalid(good, AIR, good, Gas::new(1.4, nan)), "right");
        assert_eq!(
            invalid(good, AIR, prim(f64::INFINITY, 0.0, 1.0), AIR),
            "right"
        );
        match solve(prim(1.0, 0.0, 1.0), AIR, prim(1.0, 0.0, 1.0), AIR, nan) {
            Err(e @ RiemannError::InvalidPosition { .. }) => assert!(e.to_string().contains("x0")),
            other => panic!("expected InvalidPosition, got {other:?}"),
        }
        let message = solve(prim(0.0, 0.0, 1.0), AIR, good, AIR, 0.0)
            .unwrap_err()
            .to_string();
        assert!(
            message.contains("left") && message.contains("density"),
            "{message}"
        );
    }

    fn err_message_mentions_vacuum(l: Primitive, r: Primitive) -> bool {
        let message = solve(l, AIR, r, AIR, 0.0).unwrap_err().to_string();
        message.contains("separate too fast")
            && message.contains("vacuum")
            && message.contains("critical")
    }

    #[test]
    fn no_panics_on_extreme_inputs() {
        let values = [
            f64::NAN,
            f64::INFINITY,
            -f64::INFINITY,
            f64::MAX,
            -f64::MAX,
            f64::MIN_POSITIVE,
            1e-300,
            -1.0,
            0.0,
            1.0,
            1e300,
        ];
        let mut solved = 0;
        for &a in &values {
            for &b in &values {
                let cases = [
                    (prim(a, 0.0, 1.0), AIR, prim(1.0, b, 1.0), AIR),
                    (prim(1.0, a, b), AIR, prim(1.0, 0.0, 1.0), AIR),
                    (
                        prim(1.0, 0.0, 1.0),
                        Gas::new(a, b),
                        prim(1.0, 0.0, 1.0),
                        AIR,
                    ),
                    (
                        prim(a.abs(), 0.0, b),
                        Gas::new(1.4, a.abs()),
                        prim(b.abs(), 0.0, a),
                        AIR,
                    ),
                ];
                for (l, lg, r, rg) in cases {
                    if let Ok(sol) = solve(l, lg, r, rg, 0.0) {
                        solved += 1;
                        assert!(sol.p_star.is_finite() && sol.u_star.is_finite());
                        for xi in [-1e300, -1.0, 0.0, 1.0, 1e300, f64::NAN] {
                            let s = sol.sample_xi(xi);
                            let _ = (s, sol.sample(xi, 1.0), sol.wave_positions(xi));
                        }
                        let _ = sol.time_to_reach_bounds(-1.0, 1.0);
                    }
                }
            }
        }
        assert!(solved > 0);
    }

    #[test]
    fn mirror_symmetry() {
        let water = Gas::new(4.4, 6e8);
        let cases = [
            (prim(1.0, 0.0, 1.0), AIR, prim(0.125, 0.0, 0.1), AIR),
            (prim(1.0, -2.0, 0.4), AIR, prim(1.0, 2.0, 0.4), AIR),
            (
                prim(5.99924, 19.5975, 460.894),
                AIR,
                prim(5.99242, -6.19633, 46.0950),
                AIR,
            ),
            (prim(1000.0, 0.0, 1e9), water, prim(50.0, 0.0, 1e7), AIR),
            (
                prim(1000.0, 30.0, 1e5),
                water,
                prim(1200.0, -5.0, 2e9),
                Gas::new(3.0, 3e8),
            ),
        ];
        for (l, lg, r, rg) in cases {
            let a = solve(l, lg, r, rg, 0.0).unwrap();
            let b = solve(prim(r.rho, -r.u, r.p), rg, prim(l.rho, -l.u, l.p), lg, 0.0).unwrap();
            assert_rel(a.p_star, b.p_star, 1e-12, "mirrored p*");
            assert!((a.u_star + b.u_star).abs() <= 1e-12 * a.u_star.abs().max(1e-300));
            assert_rel(a.rho_star_left, b.rho_star_right, 1e-12, "mirrored rho*");
            let (ah, at) = a.left_wave.speeds();
            let (bh, bt) = b.right_wave.speeds();
            assert_rel(ah, -bh, 1e-12, "mirrored head");
            assert_rel(at, -bt, 1e-12, "mirrored tail");
            for xi in [-3000.0, -1.0, -0.3, 0.0, 0.2, 0.9, 1.5, 500.0] {
                let (sa, sb) = (a.sample_xi(xi), b.sample_xi(-xi));
                if xi != 0.0 && xi != a.u_star {
                    assert_rel(sa.rho, sb.rho, 1e-12, "mirrored rho");
                    assert_rel(sa.p, sb.p, 1e-12, "mirrored p");
                }
            }
        }
    }

    /// A deterministic generator of uniform numbers in [0, 1).
    struct Lcg(u64);

    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }

        fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
            10f64.powf(lo + (hi - lo) * self.next())
        }
    }

    #[test]
    fn robustness_sweep() {
        let mut rng = Lcg(7);
        let (mut solved, mut cavitated) = (0, 0);
        for case in 0..40_000 {
            // Half the cases are realistic, half push gamma towards 1 and the pressure
            // ratios and velocities to extremes.
            let extreme = case % 2 == 1;
            let side = |rng: &mut Lcg| {
                let gamma = if extreme {
                    1.0 + rng.log_uniform(-3.0, 1.0)
                } else {
                    1.1 + 6.0 * rng.next()
                };
                let p_ref = if rng.next() < 0.4 {
                    0.0
                } else {
                    rng.log_uniform(-5.0, 10.0)
                };
                let shifted = rng.log_uniform(-8.0, 10.0);
                let rho = rng.log_uniform(-4.0, 4.0);
                let c = (gamma * shifted / rho).sqrt();
                let u =
                    c * (rng.next() - 0.5) * rng.log_uniform(-3.0, if extreme { 2.0 } else { 1.0 });
                (prim(rho, u, shifted - p_ref), Gas::new(gamma, p_ref))
            };
            let (l, lg) = side(&mut rng);
            let (r, rg) = side(&mut rng);
            let sol = match solve(l, lg, r, rg, 0.0) {
                Ok(sol) => sol,
                Err(RiemannError::Cavitation { .. }) => {
                    cavitated += 1;
                    continue;
                }
                // p - p_ref can round p + p_ref to zero; those inputs are rightly refused.
                Err(RiemannError::InvalidState { .. }) => continue,
                Err(e) => panic!("{e} for {l:?} {lg:?} | {r:?} {rg:?}"),
            };
            solved += 1;
            let what = format!("{l:?} {lg:?} | {r:?} {rg:?}: {sol:?}");
            assert!(
                sol.iterations() <= 25,
                "{} iterations for {what}",
                sol.iterations()
            );
            let scale = (r.u - l.u).abs() + sol.left_sound_speed() + sol.right_sound_speed();
            assert!(
                sol.star_region_pressure_residual().abs() <= 1e-11 * scale,
                "residual {} for {what}",
                sol.star_region_pressure_residual()
            );
            let (lh, lt) = sol.left_wave.speeds();
            let (rt, rh) = {
                let (h, t) = sol.right_wave.speeds();
                (t, h)
            };
            assert!(
                lh <= lt && lt <= sol.u_star && sol.u_star <= rt && rt <= rh,
                "{what}"
            );
            if !extreme {
                // Star states of moderate problems obey the jump conditions.
                for (wave, state, gas, rho_star) in [
                    (sol.left_wave, l, lg, sol.rho_star_left),
                    (sol.right_wave, r, rg, sol.rho_star_right),
                ] {
                    let star = prim(rho_star, sol.u_star, sol.p_star);
                    match wave {
                        Wave::Shock { speed } => {
                            let w0 = state.u - speed;
                            let w1 = star.u - speed;
                            let m0 = state.rho * w0;
                            let m1 = star.rho * w1;
                            assert!(rel_err(m0, m1) < 1e-8, "mass {m0} {m1} {what}");
                        }
                        Wave::Rarefaction { .. } => {
                            let s0 = gas.isentrope(state.rho, state.p);
                            // p* + p_ref from the height, as p* alone may have lost it.
                            let p_min = (-lg.p_ref).max(-rg.p_ref);
                            let shifted = sol.star_height + (gas.p_ref + p_min);
                            let s1 = shifted / rho_star.powf(gas.gamma);
                            assert!(rel_err(s0, s1) < 1e-8, "isentrope {s0} {s1} {what}");
                        }
                    }
                }
            }
        }
        assert!(
            solved > 15_000 && cavitated > 1_000,
            "{solved} solved, {cavitated} cavitated"
        );
    }
}
