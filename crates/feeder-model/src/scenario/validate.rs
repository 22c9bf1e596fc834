//! Validation of the raw structs into the typed ones: every range check names the file and
//! the key.

use super::*;

/// Range checks that name the file and key.
struct Check<'a> {
    file: &'a str,
}

impl Check<'_> {
    fn err(&self, key: &str, value: impl fmt::Display, reason: &str) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.to_string(),
            key: key.to_string(),
            value: value.to_string(),
            reason: reason.to_string(),
        }
    }

    fn finite(&self, key: &str, x: f64) -> Result<f64> {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.err(key, x, "must be a finite number"))
        }
    }

    fn positive(&self, key: &str, x: f64) -> Result<f64> {
        if self.finite(key, x)? > 0.0 {
            Ok(x)
        } else {
            Err(self.err(key, x, "must be > 0"))
        }
    }

    fn non_negative(&self, key: &str, x: f64) -> Result<f64> {
        if self.finite(key, x)? >= 0.0 {
            Ok(x)
        } else {
            Err(self.err(key, x, "must be ≥ 0"))
        }
    }

    /// An angle in degrees in [0, 90) (or (0, 90) if `strict`), returned in radians.
    fn angle(&self, key: &str, deg: f64, strict: bool) -> Result<f64> {
        self.finite(key, deg)?;
        let low_ok = if strict { deg > 0.0 } else { deg >= 0.0 };
        if !low_ok || deg >= 90.0 {
            let reason = if strict {
                "angle must be > 0° and < 90°"
            } else {
                "angle must be ≥ 0° and < 90°"
            };
            return Err(self.err(key, deg, reason));
        }
        Ok(deg.to_radians())
    }

    fn efficiency(&self, key: &str, x: f64) -> Result<f64> {
        if self.finite(key, x)? > 0.0 && x <= 1.0 {
            Ok(x)
        } else {
            Err(self.err(key, x, "efficiency must be in (0, 1]"))
        }
    }

    fn flag01(&self, key: &str, x: u8) -> Result<f64> {
        match x {
            0 | 1 => Ok(f64::from(x)),
            _ => Err(self.err(key, x, "must be 0 or 1")),
        }
    }

    fn coefficient(&self, key: &str, c: &RawCoefficient, positive: bool) -> Result<Coefficient> {
        let k = format!("{key}.value");
        let value = if positive {
            self.positive(&k, c.value)?
        } else {
            self.non_negative(&k, c.value)?
        };
        Ok(Coefficient {
            value,
            source: c.source.clone(),
        })
    }
}

impl RawScenario {
    /// Validate into a [`Scenario`].
    pub fn validate(self, origin: Origin) -> Result<Scenario> {
        let file = origin.to_string();
        let c = Check { file: &file };

        let feeder = self.feeder.map(|f| f.validate(&c)).transpose()?;
        let hopper = self.hopper.map(|h| h.validate(&c)).transpose()?;
        let material = self.material.validate(&c)?;
        let outlet = self.outlet.validate(&c)?;
        let resistance = self.resistance.map(|r| r.validate(&c)).transpose()?;
        let design = self.design.map(|d| d.validate(&c)).transpose()?;
        let site = self.site.map(|s| s.validate(&c)).transpose()?;
        if let Some(d) = &self.dem {
            d.check().map_err(|e| c.err(&e.key, e.value, &e.reason))?;
        }

        if let (Some(f), Some(h)) = (&feeder, &hopper)
            && h.length_m > f.length_m
        {
            return Err(c.err(
                "hopper.length_m",
                h.length_m,
                &format!(
                    "hopper longer than the feeder (feeder.length_m = {})",
                    f.length_m
                ),
            ));
        }
        if let (Some(f), Some(r)) = (&feeder, &resistance)
            && r.skirt_length_m.value > f.length_m
        {
            return Err(c.err(
                "resistance.skirt_length_m.value",
                r.skirt_length_m.value,
                &format!(
                    "skirts longer than the feeder (feeder.length_m = {})",
                    f.length_m
                ),
            ));
        }

        let drive_name = self
            .drive_file
            .unwrap_or_else(|| DEFAULT_DRIVE_FILE.to_string());
        if drive_name.trim().is_empty() {
            return Err(c.err("drive_file", "\"\"", "must name a file"));
        }
        let drive_file = match &origin {
            Origin::File(p) => p
                .parent()
                .unwrap_or_else(|| Path::new(""))
                .join(&drive_name),
            Origin::Builtin(b) => Path::new(b)
                .parent()
                .unwrap_or_else(|| Path::new(""))
                .join(&drive_name),
        };

        Ok(Scenario {
            origin,
            meta: Meta {
                name: self.meta.name,
                description: self.meta.description,
            },
            feeder,
            hopper,
            material,
            outlet,
            resistance,
            design,
            site,
            seed: self.seed.unwrap_or_default(),
            drive_file,
            dem: self.dem,
        })
    }
}

impl RawFeeder {
    fn validate(self, c: &Check) -> Result<Feeder> {
        let length_m = c.positive("feeder.length_m", self.length_m)?;
        let lift_m = c.finite("feeder.lift_m", self.lift_m)?;
        if lift_m.abs() >= length_m {
            return Err(c.err(
                "feeder.lift_m",
                lift_m,
                "|lift| must be smaller than feeder.length_m",
            ));
        }
        Ok(Feeder {
            length_m,
            lift_m,
            inclination_rad: (lift_m / length_m).asin(),
            belt_width_m: c.positive("feeder.belt_width_m", self.belt_width_m)?,
            belt_speed_m_s: c.positive("feeder.belt_speed_m_s", self.belt_speed_m_s)?,
            nominal_belt_speed_m_s: c
                .positive("feeder.nominal_belt_speed_m_s", self.nominal_belt_speed_m_s)?,
            design_capacity_kg_s: c
                .positive("feeder.design_capacity_tph", self.design_capacity_tph)?
                / 3.6,
            belt_mass_kg_m: c.positive("feeder.belt_mass_kg_m", self.belt_mass_kg_m)?,
            belt_thickness_m: c.positive("feeder.belt_thickness_m", self.belt_thickness_m)?,
            carry_idler_mass_kg_m: c
                .non_negative("feeder.carry_idler_mass_kg_m", self.carry_idler_mass_kg_m)?,
            return_idler_mass_kg_m: c
                .non_negative("feeder.return_idler_mass_kg_m", self.return_idler_mass_kg_m)?,
            pulley_diameter_m: c.positive("feeder.pulley_diameter_m", self.pulley_diameter_m)?,
        })
    }
}

impl RawHopper {
    fn validate(self, c: &Check) -> Result<Hopper> {
        let h = Hopper {
            length_m: c.positive("hopper.length_m", self.length_m)?,
            height_m: c.positive("hopper.height_m", self.height_m)?,
            diameter_m: c.positive("hopper.diameter_m", self.diameter_m)?,
            half_angle_rad: c.angle("hopper.half_angle_deg", self.half_angle_deg, true)?,
            front_width_m: c.positive("hopper.front_width_m", self.front_width_m)?,
            skirt_width_m: c.positive("hopper.skirt_width_m", self.skirt_width_m)?,
            wall_contact_height_m: c
                .non_negative("hopper.wall_contact_height_m", self.wall_contact_height_m)?,
            pressure_ratio_kj: c.positive("hopper.pressure_ratio_kj", self.pressure_ratio_kj)?,
            hopper_factor_m: c.flag01("hopper.hopper_factor_m", self.hopper_factor_m)?,
            bin_factor_mc: c.flag01("hopper.bin_factor_mc", self.bin_factor_mc)?,
            surcharge_factor_ms: c
                .flag01("hopper.surcharge_factor_ms", self.surcharge_factor_ms)?,
        };
        if h.front_width_m >= h.diameter_m {
            return Err(c.err(
                "hopper.front_width_m",
                h.front_width_m,
                "outlet must be narrower than the bin (hopper.diameter_m)",
            ));
        }
        Ok(h)
    }
}

impl RawMaterial {
    fn validate(self, c: &Check) -> Result<Material> {
        let rho = c.positive(
            "material.hopper_bulk_density_kg_m3",
            self.hopper_bulk_density_kg_m3,
        )?;
        let gamma = c.positive("material.specific_weight_n_m3", self.specific_weight_n_m3)?;
        // γ and ρe·g are both given by the seed (8826 vs 900·9.81 = 8829 N/m³); a large
        // mismatch is a typo in one of them.
        if ((gamma - rho * 9.81) / (rho * 9.81)).abs() > 0.05 {
            return Err(c.err(
                "material.specific_weight_n_m3",
                gamma,
                &format!(
                    "differs by more than 5 % from hopper_bulk_density_kg_m3 · g = {:.0}",
                    rho * 9.81
                ),
            ));
        }
        let m = Material {
            hopper_bulk_density_kg_m3: rho,
            specific_weight_n_m3: gamma,
            repose_angle_rad: c.angle("material.repose_angle_deg", self.repose_angle_deg, true)?,
            wall_friction_angle_rad: c.angle(
                "material.wall_friction_angle_deg",
                self.wall_friction_angle_deg,
                true,
            )?,
            effective_friction_angle_rad: c.angle(
                "material.effective_friction_angle_deg",
                self.effective_friction_angle_deg,
                true,
            )?,
            release_angle_rad: c.angle(
                "material.release_angle_deg",
                self.release_angle_deg,
                false,
            )?,
            belt_friction_mu: c.positive("material.belt_friction_mu", self.belt_friction_mu)?,
            site_bulk_density_kg_m3: c.positive(
                "material.site_bulk_density_kg_m3",
                self.site_bulk_density_kg_m3,
            )?,
        };
        if m.wall_friction_angle_rad >= m.effective_friction_angle_rad {
            return Err(c.err(
                "material.wall_friction_angle_deg",
                self.wall_friction_angle_deg,
                "must be smaller than material.effective_friction_angle_deg (Roberts' η needs \
                 sin φw / sin δ < 1)",
            ));
        }
        Ok(m)
    }
}

impl RawOutlet {
    fn validate(self, c: &Check) -> Result<Outlet> {
        Ok(Outlet {
            front_height_m: c.positive("outlet.front_height_m", self.front_height_m)?,
            outlet_width_m: c.positive("outlet.outlet_width_m", self.outlet_width_m)?,
            side_height_m: c.positive("outlet.side_height_m", self.side_height_m)?,
            skirt_width_m: c.positive("outlet.skirt_width_m", self.skirt_width_m)?,
            belt_speed_m_s: c.positive("outlet.belt_speed_m_s", self.belt_speed_m_s)?,
            bulk_density_kg_m3: c.positive("outlet.bulk_density_kg_m3", self.bulk_density_kg_m3)?,
            measured_capacity_kg_s: self
                .measured_capacity_tph
                .map(|x| {
                    c.positive("outlet.measured_capacity_tph", x)
                        .map(|x| x / 3.6)
                })
                .transpose()?,
        })
    }
}

impl RawResistance {
    fn validate(self, c: &Check) -> Result<ResistanceInputs> {
        let secondary = match self.secondary_method.as_deref().unwrap_or("explicit") {
            "explicit" => Secondary::Explicit,
            "coefficient" => {
                let raw = self.coefficient_c.as_ref().ok_or_else(|| {
                    c.err(
                        "resistance.coefficient_c",
                        "(missing)",
                        "required when secondary_method = \"coefficient\"",
                    )
                })?;
                let cc = c.coefficient("resistance.coefficient_c", raw, true)?;
                if cc.value < 1.0 {
                    return Err(c.err("resistance.coefficient_c.value", cc.value, "C must be ≥ 1"));
                }
                Secondary::Coefficient(cc)
            }
            other => {
                return Err(c.err(
                    "resistance.secondary_method",
                    format!("{other:?}"),
                    "must be \"explicit\" or \"coefficient\"",
                ));
            }
        };
        let mut pulleys = Vec::new();
        for (i, p) in self.pulleys.into_iter().enumerate() {
            let k = |s: &str| format!("resistance.pulleys[{i}].{s}");
            pulleys.push(Pulley {
                diameter_m: c.positive(&k("diameter_m"), p.diameter_m)?,
                shaft_diameter_m: c.positive(&k("shaft_diameter_m"), p.shaft_diameter_m)?,
                mean_tension_n: c.non_negative(&k("mean_tension_kn"), p.mean_tension_kn)? * 1e3,
                bearing_load_n: c.non_negative(&k("bearing_load_kn"), p.bearing_load_kn)? * 1e3,
                name: p.name,
                source: p.source,
            });
        }
        let mut cleaners = Vec::new();
        for (i, p) in self.cleaners.into_iter().enumerate() {
            let k = |s: &str| format!("resistance.cleaners[{i}].{s}");
            cleaners.push(Cleaner {
                contact_area_m2: c.positive(&k("contact_area_m2"), p.contact_area_m2)?,
                pressure_pa: c.positive(&k("pressure_pa"), p.pressure_pa)?,
                friction_mu3: c.positive(&k("friction_mu3"), p.friction_mu3)?,
                name: p.name,
                source: p.source,
            });
        }
        let mut ploughs = Vec::new();
        for (i, p) in self.ploughs.into_iter().enumerate() {
            let k = |s: &str| format!("resistance.ploughs[{i}].{s}");
            ploughs.push(Plough {
                resistance_n_per_m: c.positive(&k("resistance_n_per_m"), p.resistance_n_per_m)?,
                name: p.name,
                source: p.source,
            });
        }
        let override_n = match self.override_kn {
            None => None,
            Some(kn) => Some((
                c.positive("resistance.override_kn", kn)? * 1e3,
                self.override_source
                    .unwrap_or_else(|| "user override".to_string()),
            )),
        };
        Ok(ResistanceInputs {
            friction_factor_f: c.coefficient(
                "resistance.friction_factor_f",
                &self.friction_factor_f,
                true,
            )?,
            feed_speed_m_s: c.coefficient(
                "resistance.feed_speed_m_s",
                &self.feed_speed_m_s,
                false,
            )?,
            accel_friction_mu1: c.coefficient(
                "resistance.accel_friction_mu1",
                &self.accel_friction_mu1,
                true,
            )?,
            skirt_friction_mu2: c.coefficient(
                "resistance.skirt_friction_mu2",
                &self.skirt_friction_mu2,
                false,
            )?,
            bulk_density_kg_m3: c.coefficient(
                "resistance.bulk_density_kg_m3",
                &self.bulk_density_kg_m3,
                true,
            )?,
            skirt_length_m: c.coefficient(
                "resistance.skirt_length_m",
                &self.skirt_length_m,
                false,
            )?,
            secondary,
            pulleys,
            cleaners,
            ploughs,
            override_n,
        })
    }
}

impl RawDesign {
    fn validate(self, c: &Check) -> Result<Design> {
        let sf = c.positive("design.safety_factor", self.safety_factor)?;
        if sf < 1.0 {
            return Err(c.err("design.safety_factor", sf, "must be ≥ 1"));
        }
        Ok(Design {
            safety_factor: sf,
            coupling_efficiency: c
                .efficiency("design.coupling_efficiency", self.coupling_efficiency)?,
            gearbox_efficiency: c
                .efficiency("design.gearbox_efficiency", self.gearbox_efficiency)?,
            installed_power_w: c.positive("design.installed_power_kw", self.installed_power_kw)?
                * 1e3,
            printed_total_efficiency: self
                .printed_total_efficiency
                .map(|x| c.efficiency("design.printed_total_efficiency", x))
                .transpose()?,
        })
    }
}

impl RawSite {
    fn validate(self, c: &Check) -> Result<Site> {
        let pf = c.positive("site.power_factor", self.power_factor)?;
        if pf > 1.0 {
            return Err(c.err("site.power_factor", pf, "power factor must be in (0, 1]"));
        }
        Ok(Site {
            line_voltage_v: c.positive("site.line_voltage_v", self.line_voltage_v)?,
            startup_current_a: c.positive("site.startup_current_a", self.startup_current_a)?,
            empty_current_a: c.positive("site.empty_current_a", self.empty_current_a)?,
            power_factor: pf,
            coupling_efficiency: c
                .efficiency("site.coupling_efficiency", self.coupling_efficiency)?,
            gearbox_efficiency: c.efficiency("site.gearbox_efficiency", self.gearbox_efficiency)?,
            belt_speed_m_s: c.positive("site.belt_speed_m_s", self.belt_speed_m_s)?,
            printed_startup_power_w: self
                .printed_startup_power_kw
                .map(|x| {
                    c.positive("site.printed_startup_power_kw", x)
                        .map(|x| x * 1e3)
                })
                .transpose()?,
            printed_empty_power_w: self
                .printed_empty_power_kw
                .map(|x| {
                    c.positive("site.printed_empty_power_kw", x)
                        .map(|x| x * 1e3)
                })
                .transpose()?,
        })
    }
}
