//! The live-tunable scheme parameters: one small `Copy` struct the app can send to a running
//! simulation, applied at the next step.

use serde::{Deserialize, Serialize};

/// Which density the artificial mass flux diffuses (`scheme.md`, eq. 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum MassFluxField {
    /// Diffuse the mass density `rho = m n` (keeps `sum_i rho_i` exact for unequal masses).
    #[default]
    Rho,
    /// Diffuse the number density `n`: pumps volume across a contact once `n` jumps there.
    N,
}

impl MassFluxField {
    pub fn label(self) -> &'static str {
        match self {
            MassFluxField::Rho => "rho",
            MassFluxField::N => "n",
        }
    }
}

/// Dissipation coefficients. Each signal velocity is `alpha cbar_ij - beta w_ij`, applied to
/// approaching pairs only (`w_ij < 0`). A term with both coefficients zero is not computed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SchemeParams {
    /// Mass flux, sound-speed part. Default 0.5 (the study's optimum); 0 leaves singular
    /// spikes at a contact, larger values smear it.
    pub alpha_rho: f64,
    /// Mass flux, velocity-jump part. Default 1.0.
    pub beta_rho: f64,
    /// Viscosity, sound-speed part. Default 1.0: less lets post-shock oscillations through.
    pub alpha_v: f64,
    /// Viscosity, velocity-jump part. Default 2.0: stops interpenetration at strong shocks.
    pub beta_v: f64,
    /// Conductivity, sound-speed part. Default 0 (off); the study used 0.5 in 1D, 0.1 in 2D:
    /// smooths the pressure blip at a contact, at the cost of smearing `e` there.
    pub alpha_e: f64,
    /// Conductivity, velocity-jump part. Default 0 (off); 1.0 in 1D, 0.2 in 2D in the study.
    pub beta_e: f64,
    /// Carry the mass flux into the energy equation (`P_i / (m_i n_i^2) D_i`). Default off:
    /// in 2D it fixes magnitudes but misplaces the shock.
    pub mass_flux_in_energy: bool,
    /// Which density the mass flux diffuses. Default `rho`.
    pub mass_flux_field: MassFluxField,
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

    /// A short label for titles and recording names.
    pub fn label(&self) -> String {
        format!(
            "a_rho={} b_rho={} a_v={} b_v={} a_e={} b_e={}{}{}",
            self.alpha_rho,
            self.beta_rho,
            self.alpha_v,
            self.beta_v,
            self.alpha_e,
            self.beta_e,
            if self.mass_flux_in_energy {
                " flux->e"
            } else {
                ""
            },
            if self.mass_flux_field == MassFluxField::N {
                " flux(n)"
            } else {
                ""
            },
        )
    }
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
            mass_flux_field: MassFluxField::Rho,
        }
    }
}
