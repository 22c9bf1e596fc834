//! Materials (ν, G, ρ), pair interactions (e, μs, μr, cohesion) and the shipped library of
//! seed Tables 12–15 (coal, steel, rubber; original and optimised shear moduli).

use serde::{Deserialize, Serialize};

use crate::Error;
use crate::contact::{
    ContactModel, DampingModel, PairConstants, RollingModel, RollingRadius, TangentialModel,
};

/// Index of a material in a [`MaterialTable`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct MaterialId(pub u16);

/// Bulk elastic properties of one material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Name shown in warnings and reports.
    pub name: String,
    /// Poisson's ratio ν (−1 < ν < 0.5).
    pub poisson_ratio: f64,
    /// Shear modulus G \[Pa\].
    pub shear_modulus_pa: f64,
    /// Solid (particle) density ρ \[kg/m³\].
    pub density_kg_m3: f64,
}

impl Material {
    /// A material; checked when added to a [`MaterialTable`].
    pub fn new(name: &str, poisson_ratio: f64, shear_modulus_pa: f64, density_kg_m3: f64) -> Self {
        Self {
            name: name.to_string(),
            poisson_ratio,
            shear_modulus_pa,
            density_kg_m3,
        }
    }

    /// Young's modulus E = 2G(1 + ν) \[Pa\].
    pub fn youngs_modulus_pa(&self) -> f64 {
        2.0 * self.shear_modulus_pa * (1.0 + self.poisson_ratio)
    }

    /// Rayleigh time T_R = π R √(ρ/G) / (0.1631 ν + 0.8766) \[s\] for a sphere of radius R
    /// (reference-data §6). The usual DEM step is 10–20 % of it.
    pub fn rayleigh_time_s(&self, radius_m: f64) -> f64 {
        std::f64::consts::PI * radius_m * (self.density_kg_m3 / self.shear_modulus_pa).sqrt()
            / (0.1631 * self.poisson_ratio + 0.8766)
    }

    /// Coal, seed Table 12 (original): ν 0.2, G 2e9 Pa, ρ 1357 kg/m³.
    pub fn coal_original() -> Self {
        Self::new("coal", 0.2, 2e9, 1357.0)
    }
    /// Coal with the seed's optimised (reduced) shear modulus G 1e6 Pa (Table 13).
    pub fn coal_optimised() -> Self {
        Self::new("coal", 0.2, 1e6, 1357.0)
    }
    /// Steel (liners, skirt plates), Tables 12–13: ν 0.3, G 7.7e10 Pa, ρ 7850 kg/m³.
    pub fn steel() -> Self {
        Self::new("steel", 0.3, 7.7e10, 7850.0)
    }
    /// Belt rubber, Table 12 (original): ν 0.48, G 6e5 Pa, ρ 1700 kg/m³.
    pub fn rubber_original() -> Self {
        Self::new("rubber", 0.48, 6e5, 1700.0)
    }
    /// Belt rubber with the seed's optimised G 1e6 Pa (Table 13).
    pub fn rubber_optimised() -> Self {
        Self::new("rubber", 0.48, 1e6, 1700.0)
    }

    fn validate(&self) -> Result<(), Error> {
        let f = |field: &str, value: f64, reason: &str| Error::InvalidParameter {
            field: format!("material '{}'.{field}", self.name),
            value,
            reason: reason.to_string(),
        };
        if !(self.poisson_ratio > -1.0 && self.poisson_ratio < 0.5) {
            return Err(f(
                "poisson_ratio",
                self.poisson_ratio,
                "must lie in (-1, 0.5)",
            ));
        }
        if !(self.shear_modulus_pa.is_finite() && self.shear_modulus_pa > 0.0) {
            return Err(f("shear_modulus_pa", self.shear_modulus_pa, "must be > 0"));
        }
        if !(self.density_kg_m3.is_finite() && self.density_kg_m3 > 0.0) {
            return Err(f("density_kg_m3", self.density_kg_m3, "must be > 0"));
        }
        Ok(())
    }
}

/// Interaction properties of one material pair.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Interaction {
    /// Coefficient of restitution e (0 < e ≤ 1); sets the viscous damping ratio β.
    pub restitution: f64,
    /// Coefficient of static (sliding) friction μs: |Ft| ≤ μs·|Fn|.
    pub friction_static: f64,
    /// Coefficient of rolling friction μr (dimensionless, EDEM convention τ = μr·Fn·R).
    pub friction_rolling: f64,
    /// Cohesion energy density k \[J/m³ = N/m²\] of the linear cohesion model F = k·A.
    pub cohesion_energy_density_j_m3: f64,
    /// Sub-models composing the contact law for this pair.
    pub model: ContactModel,
}

impl Interaction {
    /// Hertz–Mindlin with EDEM rolling friction and no cohesion.
    pub fn new(restitution: f64, friction_static: f64, friction_rolling: f64) -> Self {
        Self {
            restitution,
            friction_static,
            friction_rolling,
            cohesion_energy_density_j_m3: 0.0,
            model: ContactModel::default(),
        }
    }

    /// Same, with linear cohesion energy density k \[J/m³\].
    pub fn with_cohesion(mut self, k_j_m3: f64) -> Self {
        self.cohesion_energy_density_j_m3 = k_j_m3;
        self
    }

    /// Same, with another contact model composition.
    pub fn with_model(mut self, model: ContactModel) -> Self {
        self.model = model;
        self
    }

    fn validate(&self, pair: &str) -> Result<(), Error> {
        let f = |field: &str, value: f64, reason: &str| Error::InvalidParameter {
            field: format!("interaction {pair}.{field}"),
            value,
            reason: reason.to_string(),
        };
        if !(self.restitution > 0.0 && self.restitution <= 1.0) {
            return Err(f("restitution", self.restitution, "must lie in (0, 1]"));
        }
        if !(self.friction_static.is_finite() && self.friction_static >= 0.0) {
            return Err(f("friction_static", self.friction_static, "must be >= 0"));
        }
        if !(self.friction_rolling.is_finite() && self.friction_rolling >= 0.0) {
            return Err(f("friction_rolling", self.friction_rolling, "must be >= 0"));
        }
        if !(self.cohesion_energy_density_j_m3.is_finite()
            && self.cohesion_energy_density_j_m3 >= 0.0)
        {
            return Err(f(
                "cohesion_energy_density_j_m3",
                self.cohesion_energy_density_j_m3,
                "must be >= 0",
            ));
        }
        Ok(())
    }
}

/// The materials of a simulation and the interaction of every pair.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct MaterialTable {
    materials: Vec<Material>,
    /// Symmetric, row-major `n × n`.
    interactions: Vec<Option<Interaction>>,
}

/// Ids of the shipped library materials.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct LibraryIds {
    /// Coal particles.
    pub coal: MaterialId,
    /// Steel liners and skirt plates.
    pub steel: MaterialId,
    /// Belt rubber.
    pub rubber: MaterialId,
}

/// Which shear moduli of the seed's Tables 12–15 to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LibraryVariant {
    /// Coal G 2e9 Pa, rubber G 6e5 Pa, coal–coal e 0.25 (Tables 12, 14).
    Original,
    /// Coal and rubber G 1e6 Pa, coal–coal e 0.6 (Tables 13, 15): the seed's final runs.
    Optimised,
}

impl MaterialTable {
    /// An empty table.
    pub fn new() -> Self {
        Self::default()
    }

    /// The shipped library: coal, steel and rubber of reference-data §6 (Tables 12–15).
    ///
    /// Restitution coal–coal 0.25 (original) / 0.6 (optimised), coal–steel 0.22,
    /// coal–rubber 0.27. The seed does not give μs and μr (they were tuned to the site
    /// shear force); the defaults μs = `friction_static`, μr = `friction_rolling` are the
    /// caller's (the shared LIGGGHTS deck uses 0.5 and 0.3). Wall–wall pairs never touch;
    /// they get e 0.5 and the same friction so every pair is defined.
    pub fn seed_library(
        variant: LibraryVariant,
        friction_static: f64,
        friction_rolling: f64,
    ) -> Result<(Self, LibraryIds), Error> {
        let mut t = Self::new();
        let (coal, rubber, e_cc) = match variant {
            LibraryVariant::Original => {
                (Material::coal_original(), Material::rubber_original(), 0.25)
            }
            LibraryVariant::Optimised => (
                Material::coal_optimised(),
                Material::rubber_optimised(),
                0.6,
            ),
        };
        let ids = LibraryIds {
            coal: t.add_material(coal)?,
            steel: t.add_material(Material::steel())?,
            rubber: t.add_material(rubber)?,
        };
        let i = |e| Interaction::new(e, friction_static, friction_rolling);
        t.set_interaction(ids.coal, ids.coal, i(e_cc))?;
        t.set_interaction(ids.coal, ids.steel, i(0.22))?;
        t.set_interaction(ids.coal, ids.rubber, i(0.27))?;
        t.set_interaction(ids.steel, ids.steel, i(0.5))?;
        t.set_interaction(ids.steel, ids.rubber, i(0.5))?;
        t.set_interaction(ids.rubber, ids.rubber, i(0.5))?;
        Ok((t, ids))
    }

    /// Adds a material (validated) and returns its id.
    pub fn add_material(&mut self, m: Material) -> Result<MaterialId, Error> {
        m.validate()?;
        let n = self.materials.len();
        if n >= u16::MAX as usize {
            return Err(Error::InvalidParameter {
                field: "materials".into(),
                value: n as f64,
                reason: "too many materials".into(),
            });
        }
        let mut inter = vec![None; (n + 1) * (n + 1)];
        for a in 0..n {
            for b in 0..n {
                inter[a * (n + 1) + b] = self.interactions[a * n + b].clone();
            }
        }
        self.interactions = inter;
        self.materials.push(m);
        Ok(MaterialId(n as u16))
    }

    /// Sets the interaction of a pair (both orders).
    pub fn set_interaction(
        &mut self,
        a: MaterialId,
        b: MaterialId,
        inter: Interaction,
    ) -> Result<(), Error> {
        let n = self.materials.len();
        let (ia, ib) = (a.0 as usize, b.0 as usize);
        if ia >= n || ib >= n {
            return Err(Error::UnknownMaterial(ia.max(ib)));
        }
        inter.validate(&format!(
            "{}-{}",
            self.materials[ia].name, self.materials[ib].name
        ))?;
        self.interactions[ia * n + ib] = Some(inter.clone());
        self.interactions[ib * n + ia] = Some(inter);
        Ok(())
    }

    /// Number of materials.
    pub fn len(&self) -> usize {
        self.materials.len()
    }

    /// True when no material is defined.
    pub fn is_empty(&self) -> bool {
        self.materials.is_empty()
    }

    /// A material by id.
    pub fn material(&self, id: MaterialId) -> Result<&Material, Error> {
        self.materials
            .get(id.0 as usize)
            .ok_or(Error::UnknownMaterial(id.0 as usize))
    }

    /// Mutable access to a material (e.g. to change G); pair constants are recomputed by the
    /// world when the table is set again.
    pub fn materials(&self) -> &[Material] {
        &self.materials
    }

    /// The interaction of a pair, if set.
    pub fn interaction(&self, a: MaterialId, b: MaterialId) -> Option<&Interaction> {
        let n = self.materials.len();
        self.interactions
            .get(a.0 as usize * n + b.0 as usize)
            .and_then(|x| x.as_ref())
    }

    /// Checks that every pair has an interaction.
    pub fn check_complete(&self) -> Result<(), Error> {
        let n = self.materials.len();
        for a in 0..n {
            for b in 0..n {
                if self.interactions[a * n + b].is_none() {
                    return Err(Error::MissingInteraction(
                        self.materials[a].name.clone(),
                        self.materials[b].name.clone(),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The pair constants from the materials: kept beside them so that `contact` needs no
/// material.
impl PairConstants {
    /// Mixes two materials and their interaction (reference-data §6):
    /// 1/E* = (1−ν1²)/E1 + (1−ν2²)/E2, 1/G* = 2(2−ν1)(1+ν1)/E1 + 2(2−ν2)(1+ν2)/E2.
    pub fn mix(a: &Material, b: &Material, inter: &Interaction) -> Self {
        let (e1, e2) = (a.youngs_modulus_pa(), b.youngs_modulus_pa());
        let (n1, n2) = (a.poisson_ratio, b.poisson_ratio);
        let e_star = 1.0 / ((1.0 - n1 * n1) / e1 + (1.0 - n2 * n2) / e2);
        let g_star =
            1.0 / (2.0 * (2.0 - n1) * (1.0 + n1) / e1 + 2.0 * (2.0 - n2) * (1.0 + n2) / e2);
        let m = inter.model;
        let beta = if m.damping == DampingModel::None || inter.restitution >= 1.0 {
            0.0
        } else {
            let l = inter.restitution.ln();
            l / (l * l + std::f64::consts::PI.powi(2)).sqrt()
        };
        Self {
            c_fn: 4.0 / 3.0 * e_star,
            c_sn: 2.0 * e_star,
            c_st: 8.0 * g_star,
            damp: 2.0 * (5.0f64 / 6.0).sqrt() * beta.abs(),
            tn_ratio: (4.0 * g_star / e_star).sqrt(),
            mu_s: inter.friction_static,
            mu_r: if m.rolling == RollingModel::None {
                0.0
            } else {
                inter.friction_rolling
            },
            coh_pi_k: std::f64::consts::PI * inter.cohesion_energy_density_j_m3,
            tangential: m.tangential == TangentialModel::MindlinHistory,
            rolling_effective: m.rolling_radius == RollingRadius::Effective,
            rolling_limited: m.rolling != RollingModel::ConstantTorqueUnlimited,
            e_star,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rayleigh_time_matches_spec_figures() {
        // reference-data §6: R 0.04, rho 1357, nu 0.2: G 2e9 -> ~1.1e-4 s, G 1e6 -> ~5.1e-3 s.
        let t = Material::coal_original().rayleigh_time_s(0.04);
        assert!((t - 1.1e-4).abs() < 0.05e-4, "{t}");
        let t = Material::coal_optimised().rayleigh_time_s(0.04);
        assert!((t - 5.1e-3).abs() < 0.05e-3, "{t}");
        // bench deck: 0.15 T_R = 7.637e-4 s
        assert!((0.15 * t - 7.637e-4).abs() < 1e-7, "{}", 0.15 * t);
    }

    #[test]
    fn youngs_modulus_of_steel_is_2e11() {
        let e = Material::steel().youngs_modulus_pa();
        assert!((e - 2.002e11).abs() < 1e8);
    }

    #[test]
    fn bad_input_names_the_field() {
        let mut t = MaterialTable::new();
        let err = t
            .add_material(Material::new("x", 0.6, 1e6, 1000.0))
            .unwrap_err();
        assert!(err.to_string().contains("poisson_ratio"), "{err}");
        let a = t.add_material(Material::coal_optimised()).unwrap();
        let err = t
            .set_interaction(a, a, Interaction::new(0.0, 0.5, 0.1))
            .unwrap_err();
        assert!(err.to_string().contains("restitution"), "{err}");
        assert!(t.check_complete().is_err());
    }
}
