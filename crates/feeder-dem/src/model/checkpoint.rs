//! The checkpoint of a fill: the world and the model's own state, so a restored run repeats
//! the run that wrote it.

use super::*;

/// What a checkpoint keeps of the model's own stepping state besides the world: the
/// sample accumulator, the overburden gain's accumulator, the resupply's step counter and
/// the top-up's progress. With it a run restored from a checkpoint continues with the same
/// digits as the run that wrote it.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct StepState {
    acc_n: u64,
    acc_f: [[f64; 3]; 4],
    acc_lid_f: f64,
    gain_acc: (u64, f64),
    resupply_steps: u64,
    top_up: TopUp,
}

impl FeederDem {
    /// Serialises the world and the model state (checkpoint for the cached fill).
    pub fn save(&self) -> Result<Vec<u8>, FeederDemError> {
        let meta = serde_json::to_vec(&CkptMeta {
            layout: self.layout.clone(),
            inserted_kg: self.inserted_kg,
            inserted_count: self.inserted_count,
            belt_speed_m_s: self.belt_speed_m_s,
            lid_gain: self.lid_gain,
            resupplied_kg: self.resupplied_kg,
            lid_home_z: self.lid_home_z.clone(),
            topped_up_kg: self.topped_up_kg,
            step_state: Some(StepState {
                acc_n: self.acc.n,
                acc_f: self.acc.f.map(|v| [v.x, v.y, v.z]),
                acc_lid_f: self.acc.lid_f,
                gain_acc: self.gain_acc,
                resupply_steps: self.resupply_steps,
                top_up: self.top_up,
            }),
        })
        .map_err(|e| FeederDemError::Checkpoint(e.to_string()))?;
        let mut out = (meta.len() as u64).to_le_bytes().to_vec();
        out.extend_from_slice(&meta);
        out.extend_from_slice(&self.world.save_checkpoint()?);
        Ok(out)
    }

    /// Restores a model saved by [`FeederDem::save`] for the same settings.
    pub fn load(
        bytes: &[u8],
        settings: &DemSettings,
        overburden: Option<RobertsPressure>,
    ) -> Result<Self, FeederDemError> {
        let bad = |m: &str| FeederDemError::Checkpoint(m.to_string());
        if bytes.len() < 8 {
            return Err(bad("truncated checkpoint"));
        }
        let n = u64::from_le_bytes(bytes[..8].try_into().map_err(|_| bad("truncated"))?) as usize;
        if bytes.len() < 8 + n {
            return Err(bad("truncated checkpoint"));
        }
        let meta: CkptMeta =
            serde_json::from_slice(&bytes[8..8 + n]).map_err(|e| bad(&e.to_string()))?;
        let mut world = World::load_checkpoint(&bytes[8 + n..])?;
        world.set_num_threads(settings.threads)?;
        let overburden = match settings.overburden {
            Overburden::None => None,
            _ => overburden,
        };
        // a checkpoint without the stepping state (an older cached fill) is a finished fill
        let step = meta.step_state.unwrap_or(StepState {
            acc_n: 0,
            acc_f: [[0.0; 3]; 4],
            acc_lid_f: 0.0,
            gain_acc: (0, 0.0),
            resupply_steps: 0,
            top_up: TopUp {
                done: true,
                ..TopUp::default()
            },
        });
        Ok(Self {
            world,
            geometry: generate(settings)?,
            settings: settings.clone(),
            layout: meta.layout,
            overburden,
            inserted_kg: meta.inserted_kg,
            inserted_count: meta.inserted_count,
            belt_speed_m_s: meta.belt_speed_m_s,
            lid_gain: meta.lid_gain,
            resupplied_kg: meta.resupplied_kg,
            lid_home_z: meta.lid_home_z,
            topped_up_kg: meta.topped_up_kg,
            top_up: step.top_up,
            acc: Acc {
                n: step.acc_n,
                f: step.acc_f.map(|[x, y, z]| Vec3::new(x, y, z)),
                lid_f: step.acc_lid_f,
            },
            gain_acc: step.gain_acc,
            resupply_steps: step.resupply_steps,
        })
    }
}

#[derive(Serialize, Deserialize)]
struct CkptMeta {
    layout: Layout,
    inserted_kg: f64,
    inserted_count: usize,
    belt_speed_m_s: f64,
    #[serde(default = "one")]
    lid_gain: f64,
    #[serde(default)]
    resupplied_kg: f64,
    #[serde(default)]
    lid_home_z: Option<Vec<f64>>,
    #[serde(default)]
    topped_up_kg: f64,
    #[serde(default)]
    step_state: Option<StepState>,
}

fn one() -> f64 {
    1.0
}
