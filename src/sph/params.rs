//! The live-tunable scheme parameters: one small `Copy` struct the app can send to a running
//! simulation, applied at the next step, and [`FIELDS`], the one table of them that the case
//! file's `[scheme]` section, the app's parameter panel and the solver's change log read.
//!
//! Adding a parameter: a field of [`SchemeParams`] with its default, and a line in [`FIELDS`]
//! (`coefficient!`, `switch!`, or a [`Kind::Choice`] entry); then the term that reads it.

use serde::{Deserialize, Serialize};

/// `ALL` (every choice, in the order of `LABELS`), `LABELS` (each one's case-file spelling,
/// as its serde name) and `label` of an enum of choices, from its variants and their spellings
/// in declaration order.
macro_rules! labelled {
    ($t:ident { $($v:ident => $l:literal),+ $(,)? }) => {
        impl $t {
            /// Every choice, in the order of `LABELS`.
            pub const ALL: [$t; [$($l),+].len()] = [$($t::$v),+];
            /// The case-file spelling of each choice.
            pub const LABELS: [&'static str; [$($l),+].len()] = [$($l),+];

            pub fn label(self) -> &'static str {
                Self::LABELS[self as usize]
            }
        }
    };
}

/// Which density the artificial mass flux diffuses (`scheme.md`, eq. 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum MassFluxField {
    /// Diffuse the mass density `rho = m n` (keeps `sum_i rho_i` exact for unequal masses).
    #[default]
    Rho,
    /// Diffuse the number density `n`: pumps volume across a contact once `n` jumps there.
    N,
    /// Diffuse `ln rho`, weighted by the pair's harmonic-mean density: keeps `sum_i rho_i`
    /// like `Rho`, but a particle's rate is proportional to its own `n`, so no pair with a far
    /// heavier partner drives `n` negative (`mass_flux::log_pair_term`).
    Log,
}

labelled!(MassFluxField { Rho => "rho", N => "n", Log => "log" });

/// The signal speed of the conductivity's first part (`scheme.md`, eq. 7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ConductivitySignal {
    /// `alpha_e cbar_ij`, on approaching pairs (the study).
    #[default]
    Sound,
    /// `alpha_e sqrt(|P_i - P_j| / rhobar_ij)` on every pair (Price 2008): zero where the
    /// pressure is smooth, so it acts at a contact's pressure blip and nowhere else.
    Pressure,
}

labelled!(ConductivitySignal { Sound => "sound", Pressure => "pressure" });

/// Which shock switch drives the factor on `alpha_rho` and `alpha_v` (`scheme.md`, eq. 13).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SwitchKind {
    /// Morris & Monaghan (1997): raised by compression (`-div v`), decaying on `h / (sigma c)`.
    #[default]
    MorrisMonaghan,
    /// Cullen & Dehnen (2010): raised at once to a local value set by the rate of change of
    /// `div v` times a limiter, decaying to it on `h / (sigma vsig)` (`scheme.md`, eq. 13b).
    CullenDehnen,
}

labelled!(SwitchKind { MorrisMonaghan => "morris-monaghan", CullenDehnen => "cullen-dehnen" });

/// A named set of values for every field of [`SchemeParams`]: a case file's `[scheme]` section
/// starts from one (`preset = "study"`), and its other keys override it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// The study's scheme exactly, for reproducing it (`SchemeParams::default()`).
    #[default]
    Study,
    /// The default of a case file that names no preset: one scheme for every case and pair of
    /// phases, no tuning per case (`docs/scheme.md`, "Presets").
    Robust,
}

labelled!(Preset { Study => "study", Robust => "robust" });

impl Preset {
    /// What a case file that names no preset gets.
    pub const CASE_DEFAULT: Preset = Preset::Robust;

    pub fn from_label(label: &str) -> Option<Preset> {
        Self::LABELS
            .iter()
            .position(|l| *l == label)
            .map(|i| Self::ALL[i])
    }

    /// The kernel's `eta` (`h = eta dx` on the lattice) of a case that names none, in `dim`
    /// dimensions: the study's 1.2, and 1.1 for the robust preset in 1D, where it lowers the
    /// error of every tube (at 1.0 the air-air tube gets worse again at 6400 per unit, at 0.9
    /// it breaks up at 3200; in 2D 1.1 costs the chamber at 100 per unit; docs/shocks.md).
    pub fn eta(self, dim: i64) -> f64 {
        match (self, dim) {
            (Preset::Robust, 1) => 1.1,
            _ => 1.2,
        }
    }

    /// The preset's value of every field (`skip_quiet`, which changes no result, stays on).
    pub fn params(self) -> SchemeParams {
        let study = SchemeParams::default();
        match self {
            Preset::Study => study,
            // The options of a contact between phases that the measurements support
            // (`docs/hard-cases.md`, "The robust preset at a contact of two phases").
            Preset::Robust => SchemeParams {
                // No conduction: with the shock switch, alpha_e 0.5 / beta_e 1 (the study's 1D
                // figure, which #16 measured without the switch) cost the air-air ladder its
                // order (0.57 from 400 to 1600) and Leblanc its bound, and beta_e 1 alone cost
                // the chamber's e along +x (4.34e-2 against 4.08e-2). Pressure-signal conduction
                // at 0.3, gated by the switch and kept between equal masses, meets Sedov at 50
                // and 100 but costs the chamber at 100 10 % in e: docs/shocks.md.
                alpha_e: 0.0,
                beta_e: 0.0,
                mass_flux_between_phases: false,
                // The flux across a mass jump only: between equal masses it moves n off the
                // particles' spacing at shocks (Toro 3, Sedov, docs/shocks.md).
                mass_flux_equal_masses: false,
                conduction_between_phases: false,
                impedance_mean: true,
                viscous_heat_by_mass: true,
                interface_pressure: true,
                interface_velocity: true,
                // The start in pressure balance (the moving contact, `tests/phases.rs`).
                start_pressure_exact: true,
                preset: Preset::Robust,
                // #17 (docs/shocks.md): the mass flux only at shocks.
                shock_switch: true,
                switch_min: 0.0,
                switch_viscosity: false,
                ..study
            },
        }
    }
}

/// The scheme's parameters: the `[scheme]` section of a case file. What each one does, its
/// range and its case-file key are in [`FIELDS`]; the defaults are those of the study
/// ([`Preset::Study`]).
///
/// Dissipation coefficients come in pairs: each signal velocity is `alpha cbar_ij - beta w_ij`,
/// applied to approaching pairs only (`w_ij < 0`). A term with both coefficients zero is not
/// computed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SchemeParams {
    pub alpha_rho: f64,
    pub beta_rho: f64,
    pub alpha_v: f64,
    pub beta_v: f64,
    pub alpha_e: f64,
    pub beta_e: f64,
    pub mass_flux_in_energy: bool,
    /// The mass flux carries its specific energy: the mass a pair's flux moves, `|t_ij| /
    /// nbar_ij`, mixes `e` between the two as a conduction (`docs/scheme.md`, eq. 5).
    pub mass_flux_carries_energy: bool,
    pub mass_flux_field: MassFluxField,
    pub grad_h: bool,
    /// Set each particle's starting `e` from its summed density, so that its pressure is the
    /// region's exactly at `t = 0` (fixed for a run).
    pub start_pressure_exact: bool,
    pub mass_flux_between_phases: bool,
    /// Let the mass flux act between particles of equal mass (off: only across a jump of the
    /// particle mass, which with equal volumes is a contact).
    pub mass_flux_equal_masses: bool,
    /// Let conduction act across a jump of the particle mass (off: only between equal masses).
    pub conduction_across_mass_jumps: bool,
    pub conduction_between_phases: bool,
    pub impedance_mean: bool,
    pub viscous_heat_by_mass: bool,
    pub interface_pressure: bool,
    pub interface_velocity: bool,
    pub skip_quiet: bool,
    /// The shock switch (`docs/scheme.md`, eq. 13): each particle's factor on `alpha_rho` and
    /// `alpha_v`, raised by compression and decaying to `switch_min` elsewhere.
    pub shock_switch: bool,
    pub switch_min: f64,
    /// The factor every particle starts at (clamped to `[switch_min, 1]`).
    pub switch_start: f64,
    pub switch_decay: f64,
    pub switch_viscosity: bool,
    /// Which switch drives the factor (Morris & Monaghan, or Cullen & Dehnen with its limiter).
    pub switch_kind: SwitchKind,
    /// Scale the conductivity's signal (both parts) by the pair's mean shock-switch factor.
    pub conduction_switch: bool,
    /// Scale the conductivity's signal (both parts) by one less the pair's mean shock-switch
    /// factor: conduction where the switch is quiet (a contact after the start), not at shocks.
    pub conduction_quiet: bool,
    /// Drive the conduction by the pair's pressure difference (in units of `e`), not by `e_i -
    /// e_j`.
    pub conduction_of_pressure: bool,
    /// Weight the pressure-signal conduction by the pair's relative pressure jump.
    pub conduction_by_jump: bool,
    pub conduction_jump_min: f64,
    pub conductivity_signal: ConductivitySignal,
    /// The preset the other fields started from (`label` names what differs from it).
    pub preset: Preset,
}

impl Default for SchemeParams {
    fn default() -> Self {
        SchemeParams {
            alpha_rho: 0.5,
            beta_rho: 1.0,
            alpha_v: 1.0,
            beta_v: 2.0,
            alpha_e: 0.0,
            beta_e: 0.0,
            mass_flux_in_energy: false,
            mass_flux_carries_energy: false,
            mass_flux_field: MassFluxField::Rho,
            grad_h: true,
            start_pressure_exact: false,
            mass_flux_between_phases: true,
            mass_flux_equal_masses: true,
            conduction_across_mass_jumps: true,
            conduction_between_phases: true,
            impedance_mean: false,
            viscous_heat_by_mass: false,
            interface_pressure: false,
            interface_velocity: false,
            skip_quiet: true,
            shock_switch: false,
            switch_min: 0.1,
            switch_start: 1.0,
            switch_decay: 0.1,
            switch_viscosity: true,
            switch_kind: SwitchKind::MorrisMonaghan,
            conduction_switch: false,
            conduction_quiet: false,
            conduction_of_pressure: false,
            conduction_by_jump: false,
            conduction_jump_min: 0.0,
            conductivity_signal: ConductivitySignal::Sound,
            preset: Preset::Study,
        }
    }
}

/// Left/right in the app moves a coefficient by this much, and by the fine step with shift.
pub const COEFFICIENT_STEP: f64 = 0.1;
pub const COEFFICIENT_FINE_STEP: f64 = 0.01;

/// What sort of value a field holds, and how the app edits it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// A dissipation coefficient, in `[0, SchemeParams::MAX_COEFFICIENT]`; the app's
    /// left/right keys move it by `step` (by `fine_step` with shift).
    Coefficient { step: f64, fine_step: f64 },
    /// On or off.
    Switch,
    /// One of a few named choices, written as their label in a case file.
    Choice { labels: &'static [&'static str] },
}

/// A field's value; [`FieldValue::Choice`] is an index into the field's labels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FieldValue {
    Number(f64),
    Switch(bool),
    Choice(usize),
}

/// One parameter of the scheme: its case-file key (under `[scheme]`), what it does, what it
/// holds, and how to read and write it on a [`SchemeParams`].
#[derive(Debug)]
pub struct Field {
    /// The key under `[scheme]`, the name of the `SchemeParams` field and of the app's row.
    pub key: &'static str,
    /// What it does, in one line.
    pub doc: &'static str,
    /// How [`SchemeParams::label`] names it: `tag=value` for a coefficient; a switch or a
    /// choice shows only when it differs from its default, as `tag` or `tag(label)`.
    pub tag: &'static str,
    pub kind: Kind,
    get: fn(&SchemeParams) -> FieldValue,
    /// Stores a value of the field's kind (the only kind [`Field::set`] lets through).
    put: fn(&mut SchemeParams, FieldValue),
}

/// Fields are told apart by their key.
impl PartialEq for Field {
    fn eq(&self, other: &Field) -> bool {
        self.key == other.key
    }
}
impl Eq for Field {}

/// The table's entry for the `SchemeParams` field `$name`, held as `FieldValue::$held`.
macro_rules! field {
    ($name:ident, $held:ident, $kind:expr, $tag:literal, $doc:literal) => {
        Field {
            key: stringify!($name),
            doc: $doc,
            tag: $tag,
            kind: $kind,
            get: |p| FieldValue::$held(p.$name),
            put: |p, v| {
                if let FieldValue::$held(x) = v {
                    p.$name = x;
                }
            },
        }
    };
}

macro_rules! coefficient {
    ($name:ident, $tag:literal, $doc:literal) => {
        field!(
            $name,
            Number,
            Kind::Coefficient {
                step: COEFFICIENT_STEP,
                fine_step: COEFFICIENT_FINE_STEP,
            },
            $tag,
            $doc
        )
    };
}

macro_rules! switch {
    ($name:ident, $tag:literal, $doc:literal) => {
        field!($name, Switch, Kind::Switch, $tag, $doc)
    };
}

/// The table's entry for the `SchemeParams` field `$name` of the choice enum `$enum` (with
/// its `ALL` and `LABELS`), held as its index.
macro_rules! choice {
    ($name:ident, $enum:ident, $tag:literal, $doc:literal) => {
        Field {
            key: stringify!($name),
            doc: $doc,
            tag: $tag,
            kind: Kind::Choice {
                labels: &$enum::LABELS,
            },
            get: |p| FieldValue::Choice(p.$name as usize),
            put: |p, v| {
                if let FieldValue::Choice(i) = v
                    && let Some(&f) = $enum::ALL.get(i)
                {
                    p.$name = f;
                }
            },
        }
    };
}

/// Every parameter of the scheme, in the order the app lists them.
pub const FIELDS: &[Field] = &[
    coefficient!(
        alpha_rho,
        "a_rho",
        "Mass flux, sound-speed part. 0.5 is the study's optimum; 0 leaves singular spikes at a contact, larger values smear it."
    ),
    coefficient!(beta_rho, "b_rho", "Mass flux, velocity-jump part."),
    coefficient!(
        alpha_v,
        "a_v",
        "Viscosity, sound-speed part. Below 1, post-shock oscillations come through."
    ),
    coefficient!(
        beta_v,
        "b_v",
        "Viscosity, velocity-jump part. 2 stops interpenetration at strong shocks."
    ),
    coefficient!(
        alpha_e,
        "a_e",
        "Conductivity, sound-speed part (the study: 0.5 in 1D, 0.1 in 2D). Smooths the pressure blip at a contact and smears e there."
    ),
    coefficient!(
        beta_e,
        "b_e",
        "Conductivity, velocity-jump part (the study: 1.0 in 1D, 0.2 in 2D)."
    ),
    switch!(
        mass_flux_in_energy,
        "flux->e",
        "Carry the mass flux into the energy equation (P_i / (m_i n_i^2) D_i). In 2D it fixes magnitudes but misplaces the shock."
    ),
    switch!(
        mass_flux_carries_energy,
        "flux-carries-e",
        "The mass flux carries its energy: the mass a pair's flux moves (|t_ij| / nbar_ij) brings the donor's e to the receiver, written as a conduction between the two so that sum m e is kept; the alternative to mass_flux_in_energy's Gibbs term."
    ),
    choice!(
        mass_flux_field,
        MassFluxField,
        "flux",
        "Which density the mass flux diffuses: rho keeps the total mass exact for unequal masses, n pumps volume across a contact."
    ),
    switch!(
        grad_h,
        "no-grad-h",
        "The grad-h correction Omega of the density sum's smoothing length; off, every Omega is 1."
    ),
    switch!(
        start_pressure_exact,
        "p0-exact",
        "Start each particle's e from its summed density (m n), so its pressure is its region's exactly at t = 0; off, e comes from the region's rho and the summed n leaves p off by about 1e-5 relative, which a stiff liquid turns into 0.3 of the air's pressure. Fixed for a run."
    ),
    switch!(
        mass_flux_between_phases,
        "flux-within-phases",
        "Let the mass flux act between particles of different phases (the scheme as written). Off, mass stays in its phase, which keeps stiff liquids from cavitating at a contact."
    ),
    switch!(
        mass_flux_equal_masses,
        "flux-at-mass-jumps",
        "Let the mass flux act between particles of equal mass (the scheme as written). Off, it acts only across a jump of the particle mass (with equal volumes, a contact): between equal masses it changes n without moving a particle, so n drifts from the particles' spacing at a shock (3.6 % in Toro's test 3) and the error does not shrink with resolution."
    ),
    switch!(
        conduction_across_mass_jumps,
        "cond-equal-masses",
        "Let the conductivity act across a jump of the particle mass (the scheme as written). Off, it acts only between particles of equal mass: across a contact of two densities (unequal masses with equal volumes) heat flows from the light side and moves the contact; between equal masses it smooths a blast's core and a contact of one density's start-up."
    ),
    switch!(
        conduction_between_phases,
        "cond-within-phases",
        "Let the conductivity act between particles of different phases (the scheme as written). Off, no heat flows across a contact of two phases (REMIX SPH's choice)."
    ),
    switch!(
        impedance_mean,
        "impedance",
        "Pairs of two phases take the impedance mean 2 Z_i Z_j / (Z_i + Z_j) (Z = rho c) in their dissipation instead of rhobar cbar, which the heavy phase dominates (Rezavand, Zhang and Hu 2020)."
    ),
    switch!(
        viscous_heat_by_mass,
        "heat-by-mass",
        "A pair of two phases shares its viscous heat in proportion to mass (one specific heating for both), not equally: a gas particle beside a liquid one no longer takes a thousand times the liquid's heating."
    ),
    switch!(
        interface_pressure,
        "p*",
        "Pairs of two phases push with the interface pressure p* = (p_i Z_j + p_j Z_i) / (Z_i + Z_j) at both ends instead of their own P_i, P_j, the work kept in the energy (Rezavand, Zhang and Hu 2020)."
    ),
    switch!(
        interface_velocity,
        "u*",
        "Pairs of two phases split their compression (the divergence and the pressure work) by the acoustic interface velocity: Z_j / (Z_i + Z_j) to i, so the gas is compressed and the stiff liquid beside it is not (Rezavand, Zhang and Hu 2020)."
    ),
    switch!(
        skip_quiet,
        "no-skip",
        "Skip the fluid particles at rest in a uniform state, two supports from any disturbance: their rates are zero to round-off. Off, every particle is computed."
    ),
    switch!(
        shock_switch,
        "switch",
        "Shock switch (Morris & Monaghan 1997): alpha_rho and alpha_v times each particle's factor, raised by compression (-div v) and decaying to switch_min elsewhere; keeps the dissipation at shocks, out of contacts and rarefactions."
    ),
    coefficient!(
        switch_min,
        "sw_min",
        "Shock switch: the factor where nothing compresses (at most 1)."
    ),
    coefficient!(
        switch_start,
        "sw_start",
        "Shock switch: the factor every particle starts at (1: the start-up keeps the full dissipation; switch_min: only what compression raises)."
    ),
    coefficient!(
        switch_decay,
        "sw_decay",
        "Shock switch: the factor decays to switch_min over h / (switch_decay c), about 1 / switch_decay smoothing lengths of sound travel."
    ),
    switch!(
        switch_viscosity,
        "switch-flux-only",
        "Shock switch: scale alpha_v too (off, the switch acts on the mass flux alone and the viscosity keeps its full alpha_v)."
    ),
    choice!(
        switch_kind,
        SwitchKind,
        "sw",
        "Shock switch: morris-monaghan raises the factor by compression (-div v); cullen-dehnen (Cullen & Dehnen 2010) sets it at once to h^2 A / (vsig^2 + h^2 A), A the limited rate at which div v falls, ahead of a shock, and lets it decay on h / (switch_decay vsig). Both floor it at switch_min."
    ),
    switch!(
        conduction_switch,
        "switch-cond",
        "Shock switch: scale the conductivity's signal (both parts, either signal) by the pair's mean factor too, so heat flows at shocks and out of a blast's start but not across a contact once the factor has decayed there. Needs shock_switch."
    ),
    switch!(
        conduction_quiet,
        "quiet-cond",
        "Shock switch: scale the conductivity's signal (both parts, either signal) by 1 - the pair's mean factor, so heat flows where the switch has decayed (a contact after the start) and not at a shock or during the start, where every factor is 1. Needs shock_switch; not with conduction_switch."
    ),
    switch!(
        conduction_of_pressure,
        "cond-of-p",
        "Drive the conduction (either signal) by the pair's pressure difference in units of e, (P_i - P_j)(e_i + e_j)/(P_i + P_j), instead of e_i - e_j: heat flows from the higher pressure to the lower and stops when they are equal, so a contact in pressure balance keeps its jump of e."
    ),
    switch!(
        conduction_by_jump,
        "cond-jump",
        "Pressure-signal conduction times a weight of the pair's relative pressure jump f = |P_i - P_j| / (|P_i| + |P_j|): max(0, (f - conduction_jump_min) / (1 - conduction_jump_min)), full across a jump into near vacuum (a blast's core and front), zero at a contact's blip or a weak shock's pairs below the threshold. Only with conductivity_signal = pressure."
    ),
    coefficient!(
        conduction_jump_min,
        "cj_min",
        "Conduction by the jump: the threshold of f (a pressure ratio r gives f = (r - 1) / (r + 1): 1/3 is r = 2); at 1 or more nothing conducts."
    ),
    choice!(
        conductivity_signal,
        ConductivitySignal,
        "cond",
        "The signal of the conductivity's alpha_e part: sound is alpha_e cbar on approaching pairs, pressure is alpha_e sqrt(|P_i - P_j| / rhobar) on every pair (Price 2008), which acts only where the pressure jumps."
    ),
    Field {
        key: "preset",
        doc: "The set of values the others start from: study is the study's scheme exactly, robust the default of a case that names none. Choosing one sets every field to it.",
        tag: "preset",
        kind: Kind::Choice {
            labels: &Preset::LABELS,
        },
        get: |p| FieldValue::Choice(p.preset as usize),
        put: |p, v| {
            if let FieldValue::Choice(i) = v
                && let Some(&preset) = Preset::ALL.get(i)
            {
                *p = SchemeParams {
                    skip_quiet: p.skip_quiet,
                    ..preset.params()
                };
            }
        },
    },
];

/// The field of a `[scheme]` key.
pub fn field(key: &str) -> Option<&'static Field> {
    FIELDS.iter().find(|f| f.key == key)
}

impl Field {
    /// The field's value in `p`.
    pub fn get(&self, p: &SchemeParams) -> FieldValue {
        (self.get)(p)
    }

    /// Sets the field in `p` to `v` if [`Field::accepts`] it; false (and `p` unchanged) if not.
    pub fn set(&self, p: &mut SchemeParams, v: FieldValue) -> bool {
        let ok = self.accepts(v);
        if ok {
            (self.put)(p, v);
        }
        ok
    }

    /// Whether `v` is of this field's kind and in its range.
    pub fn accepts(&self, v: FieldValue) -> bool {
        match (self.kind, v) {
            (Kind::Coefficient { .. }, FieldValue::Number(x)) => {
                self.range().is_some_and(|(lo, hi)| x >= lo && x <= hi)
            }
            (Kind::Switch, FieldValue::Switch(_)) => true,
            (Kind::Choice { labels }, FieldValue::Choice(i)) => i < labels.len(),
            _ => false,
        }
    }

    /// The range of a coefficient.
    pub fn range(&self) -> Option<(f64, f64)> {
        match self.kind {
            Kind::Coefficient { .. } => Some((0.0, SchemeParams::MAX_COEFFICIENT)),
            _ => None,
        }
    }

    pub fn is_coefficient(&self) -> bool {
        matches!(self.kind, Kind::Coefficient { .. })
    }

    /// The value as a case file writes it (`0.5`, `true`, `rho`).
    pub fn show(&self, v: FieldValue) -> String {
        match (self.kind, v) {
            (Kind::Choice { labels }, FieldValue::Choice(i)) => {
                labels.get(i).copied().unwrap_or("?").to_string()
            }
            (_, FieldValue::Number(x)) => x.to_string(),
            (_, FieldValue::Switch(on)) => on.to_string(),
            (_, FieldValue::Choice(i)) => i.to_string(),
        }
    }

    /// What the case file may give for this key, in words.
    pub fn allowed(&self) -> String {
        match self.kind {
            Kind::Coefficient { .. } => {
                format!("a number in [0, {}]", SchemeParams::MAX_COEFFICIENT)
            }
            Kind::Switch => "true or false".to_string(),
            Kind::Choice { labels } => {
                let quoted: Vec<String> = labels.iter().map(|l| format!("{l:?}")).collect();
                format!("one of {}", quoted.join(", "))
            }
        }
    }
}

impl SchemeParams {
    /// Largest coefficient a case or the app accepts.
    pub const MAX_COEFFICIENT: f64 = 10.0;

    pub fn mass_flux_on(&self) -> bool {
        self.alpha_rho != 0.0 || self.beta_rho != 0.0
    }
    pub fn viscosity_on(&self) -> bool {
        self.alpha_v != 0.0 || self.beta_v != 0.0
    }
    pub fn conductivity_on(&self) -> bool {
        self.alpha_e != 0.0 || self.beta_e != 0.0
    }
    /// The shock switch acts: it scales an `alpha` that is not zero, or gates a conduction
    /// that is on (`conduction_switch`, `conduction_quiet`).
    pub fn switch_on(&self) -> bool {
        self.shock_switch
            && (self.alpha_rho != 0.0
                || self.alpha_v != 0.0
                || ((self.conduction_switch || self.conduction_quiet) && self.conductivity_on()))
    }

    /// A short label for titles and recording names: the preset, every coefficient, then the
    /// switches and choices that differ from the preset's (`study: a_rho=0.5 ... b_e=0 flux(n)`).
    pub fn label(&self) -> String {
        let defaults = self.preset.params();
        let mut coefficients = Vec::new();
        let mut options = String::new();
        // The switch's coefficients are named only when it is on.
        let shown = |f: &&Field| {
            f.key != "preset"
                && (self.shock_switch || !f.key.starts_with("switch_"))
                && (self.conduction_by_jump || f.key != "conduction_jump_min")
        };
        for f in FIELDS.iter().filter(shown) {
            let v = f.get(self);
            match v {
                FieldValue::Number(x) => coefficients.push(format!("{}={x}", f.tag)),
                _ if v == f.get(&defaults) => {}
                FieldValue::Switch(_) => options += &format!(" {}", f.tag),
                FieldValue::Choice(_) => options += &format!(" {}({})", f.tag, f.show(v)),
            }
        }
        format!(
            "{}: {}{options}",
            self.preset.label(),
            coefficients.join(" ")
        )
    }
}

/// The value `v` of field `f` as a case file writes it.
fn toml_value(f: &Field, v: FieldValue) -> toml::Value {
    match v {
        FieldValue::Number(x) => toml::Value::Float(x),
        FieldValue::Switch(on) => toml::Value::Boolean(on),
        FieldValue::Choice(_) => toml::Value::String(f.show(v)),
    }
}

/// Completes a case file's `[scheme]` table: every key it leaves out takes the value of its
/// `preset` ([`Preset::CASE_DEFAULT`] when it names none), which it returns. A `preset` that is
/// not a preset's name is left for the reader to refuse, naming the key (`None`).
pub fn fill_from_preset(scheme: &mut toml::Table) -> Option<Preset> {
    let named = scheme
        .get("preset")
        .map(|v| v.as_str().and_then(Preset::from_label));
    let preset = match named {
        None => Preset::CASE_DEFAULT,
        Some(Some(p)) => p,
        Some(None) => return None,
    };
    let base = preset.params();
    for f in FIELDS {
        if !scheme.contains_key(f.key) {
            scheme.insert(f.key.to_string(), toml_value(f, f.get(&base)));
        }
    }
    Some(preset)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::de::{self, Visitor};

    /// Each labelled enum's `LABELS` are its serde names, in the order of `ALL`, and `label`
    /// reads them: the case file, the TUI and `summary.json` spell a choice one way.
    #[test]
    fn labels_are_the_serde_names() {
        fn check<T: Serialize + Copy>(
            all: &[T],
            labels: &[&str],
            label: impl Fn(T) -> &'static str,
        ) {
            assert_eq!(all.len(), labels.len());
            for (&v, &l) in all.iter().zip(labels) {
                assert_eq!(serde_json::to_value(v).unwrap(), serde_json::json!(l));
                assert_eq!(label(v), l);
            }
        }
        check(
            &MassFluxField::ALL,
            &MassFluxField::LABELS,
            MassFluxField::label,
        );
        check(
            &ConductivitySignal::ALL,
            &ConductivitySignal::LABELS,
            ConductivitySignal::label,
        );
        check(&SwitchKind::ALL, &SwitchKind::LABELS, SwitchKind::label);
        check(&Preset::ALL, &Preset::LABELS, Preset::label);
    }

    /// A deserializer that only records the field names a struct asks for.
    struct FieldNames(&'static [&'static str]);

    impl<'de> de::Deserializer<'de> for &mut FieldNames {
        type Error = de::value::Error;

        fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Self::Error> {
            Err(de::Error::custom("only a struct is read"))
        }

        fn deserialize_struct<V: Visitor<'de>>(
            self,
            _name: &'static str,
            fields: &'static [&'static str],
            _: V,
        ) -> Result<V::Value, Self::Error> {
            self.0 = fields;
            Err(de::Error::custom("names taken"))
        }

        serde::forward_to_deserialize_any! {
            bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes
            byte_buf option unit unit_struct newtype_struct seq tuple tuple_struct map enum
            identifier ignored_any
        }
    }

    #[test]
    fn the_table_lists_every_field_of_the_struct_in_order() {
        let mut names = FieldNames(&[]);
        let _ = SchemeParams::deserialize(&mut names);
        let keys: Vec<&str> = FIELDS.iter().map(|f| f.key).collect();
        assert_eq!(names.0, keys.as_slice());
    }

    /// A value of `f` other than its default, and how a case file writes it.
    fn other_value(f: &Field) -> (FieldValue, String) {
        match (f.kind, f.get(&SchemeParams::default())) {
            (_, FieldValue::Number(x)) => (FieldValue::Number(x + 0.25), format!("{:?}", x + 0.25)),
            (_, FieldValue::Switch(on)) => (FieldValue::Switch(!on), (!on).to_string()),
            (Kind::Choice { labels }, FieldValue::Choice(i)) => {
                let j = (i + 1) % labels.len();
                (FieldValue::Choice(j), format!("{:?}", labels[j]))
            }
            (k, v) => panic!("{}: kind {k:?} holds {v:?}", f.key),
        }
    }

    /// A `[scheme]` table read as the case loader reads it (filled from its preset).
    fn read_scheme(text: &str) -> SchemeParams {
        let mut table: toml::Table = toml::from_str(text).unwrap_or_else(|e| panic!("{text}: {e}"));
        fill_from_preset(&mut table);
        toml::Value::Table(table)
            .try_into()
            .unwrap_or_else(|e| panic!("{text}: {e}"))
    }

    #[test]
    fn each_key_of_a_case_file_reaches_the_field_the_table_reads() {
        let defaults = SchemeParams::default();
        for f in FIELDS.iter().filter(|f| f.key != "preset") {
            let (value, written) = other_value(f);
            let text = format!("preset = \"study\"\n{} = {written}", f.key);
            let p = read_scheme(&text);
            assert_eq!(f.get(&p), value, "{text}");
            for g in FIELDS.iter().filter(|g| g.key != f.key) {
                assert_eq!(g.get(&p), g.get(&defaults), "{text} changed {}", g.key);
            }
            // And the table's setter writes the same field.
            let mut q = defaults;
            assert!(f.set(&mut q, value), "{}", f.key);
            assert_eq!(q, p, "{}", f.key);
        }
    }

    #[test]
    fn a_preset_gives_every_field_its_value_and_keys_override_it() {
        let preset = field("preset").expect("the table has a preset row");
        for (i, &named) in Preset::ALL.iter().enumerate() {
            let text = format!("preset = {:?}", named.label());
            assert_eq!(read_scheme(&text), named.params(), "{text}");
            assert_eq!(named.params().preset, named, "{text}");
            // Choosing the preset in the app sets every field to it, but keeps skip_quiet.
            let mut p = SchemeParams {
                alpha_v: 3.0,
                skip_quiet: false,
                ..SchemeParams::default()
            };
            assert!(preset.set(&mut p, FieldValue::Choice(i)));
            assert_eq!(
                p,
                SchemeParams {
                    skip_quiet: false,
                    ..named.params()
                }
            );
            // A key the file gives wins over the preset's value.
            let p = read_scheme(&format!("{text}\nalpha_v = 3.0"));
            assert_eq!((p.preset, p.alpha_v), (named, 3.0));
        }
        // A file that names none gets the case default; study is `SchemeParams::default()`.
        assert_eq!(read_scheme(""), Preset::CASE_DEFAULT.params());
        assert_eq!(Preset::Study.params(), SchemeParams::default());
        // A wrong name is left for the reader to refuse.
        let mut table: toml::Table = toml::from_str("preset = \"fast\"").unwrap();
        fill_from_preset(&mut table);
        assert!(
            toml::Value::Table(table)
                .try_into::<SchemeParams>()
                .is_err()
        );
    }

    #[test]
    fn set_refuses_other_kinds_and_values_out_of_range() {
        for f in FIELDS {
            let mut p = SchemeParams::default();
            let wrong = match f.kind {
                Kind::Coefficient { .. } => vec![
                    FieldValue::Number(-0.1),
                    FieldValue::Number(SchemeParams::MAX_COEFFICIENT + 0.1),
                    FieldValue::Number(f64::NAN),
                    FieldValue::Switch(true),
                ],
                Kind::Switch => vec![FieldValue::Number(1.0), FieldValue::Choice(0)],
                Kind::Choice { labels } => {
                    vec![FieldValue::Choice(labels.len()), FieldValue::Switch(false)]
                }
            };
            for v in wrong {
                assert!(!f.set(&mut p, v), "{} took {v:?}", f.key);
                assert_eq!(p, SchemeParams::default(), "{} changed by {v:?}", f.key);
            }
        }
    }

    #[test]
    fn the_summary_names_the_preset_and_every_field() {
        let json = serde_json::to_value(SchemeParams::default()).unwrap();
        let keys: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(|k| k.as_str())
            .collect();
        let mut fields: Vec<&str> = FIELDS.iter().map(|f| f.key).collect();
        fields.sort_unstable();
        assert_eq!(keys, fields);
        assert_eq!(json["preset"], "study");
        for m in MassFluxField::ALL {
            assert_eq!(
                serde_json::to_string(&m).unwrap(),
                format!("{:?}", m.label())
            );
        }
    }

    /// The switch runs where it scales something: an alpha of the flux or the viscosity, or
    /// a gated conduction with both of those off.
    #[test]
    fn the_switch_runs_where_it_gates_anything() {
        let off = SchemeParams {
            shock_switch: true,
            alpha_rho: 0.0,
            alpha_v: 0.0,
            alpha_e: 0.5,
            ..SchemeParams::default()
        };
        assert!(!off.switch_on());
        assert!(
            SchemeParams {
                conduction_switch: true,
                ..off
            }
            .switch_on()
        );
        assert!(
            !SchemeParams {
                conduction_switch: true,
                alpha_e: 0.0,
                ..off
            }
            .switch_on()
        );
        assert!(
            SchemeParams {
                alpha_v: 1.0,
                ..off
            }
            .switch_on()
        );
    }

    #[test]
    fn label_names_coefficients_and_options_off_their_defaults() {
        let mut p = SchemeParams::default();
        assert_eq!(
            p.label(),
            "study: a_rho=0.5 b_rho=1 a_v=1 b_v=2 a_e=0 b_e=0"
        );
        p.mass_flux_in_energy = true;
        p.mass_flux_field = MassFluxField::N;
        p.grad_h = false;
        p.alpha_e = 0.25;
        assert_eq!(
            p.label(),
            "study: a_rho=0.5 b_rho=1 a_v=1 b_v=2 a_e=0.25 b_e=0 flux->e flux(n) no-grad-h"
        );
        p.shock_switch = true;
        p.conductivity_signal = ConductivitySignal::Pressure;
        assert_eq!(
            p.label(),
            "study: a_rho=0.5 b_rho=1 a_v=1 b_v=2 a_e=0.25 b_e=0 sw_min=0.1 sw_start=1 sw_decay=0.1 flux->e flux(n) no-grad-h switch cond(pressure)"
        );
    }
}
