//! Checkpoints: the byte format (magic, main block, extension block) and saving and
//! restoring a complete world.

use serde::{Deserialize, Serialize};

use super::walls::ForceAccum;
use super::{World, flow};
use crate::Error;

/// State kept outside the main checkpoint block so that checkpoints of earlier versions
/// still load: wall names, wall force averages, flow counters.
#[derive(Debug, Default, Serialize, Deserialize)]
pub(super) struct CheckpointExt {
    wall_names: Vec<Option<String>>,
    wall_averages: Vec<Option<ForceAccum>>,
    flows: Vec<flow::FlowCounter>,
}

/// Checkpoint magic. Version 2 has the same layout as 1 but leaves the (now unused) per-pair
/// output buffer empty, which version-1 readers cannot run with; version 3 also leaves the
/// per-pair constants empty (recomputed by the kernel), which older readers reject; version 4
/// is version 3 followed by an extension block ([`CheckpointExt`]). All four are read.
const CHECKPOINT_MAGIC: &[u8; 8] = b"DEMCKPT4";
const CHECKPOINT_MAGIC_V3: &[u8; 8] = b"DEMCKPT3";
const CHECKPOINT_MAGIC_V2: &[u8; 8] = b"DEMCKPT2";
const CHECKPOINT_MAGIC_V1: &[u8; 8] = b"DEMCKPT1";

impl World {
    /// Serialises the complete state (particles, clumps, walls, contact history, neighbour
    /// lists, sources with their RNG state) so that a restarted run continues bit for bit.
    pub fn save_checkpoint(&self) -> Result<Vec<u8>, Error> {
        let mut out = CHECKPOINT_MAGIC.to_vec();
        let err = |e: bincode::Error| Error::Checkpoint(e.to_string());
        bincode::serialize_into(&mut out, self).map_err(err)?;
        let ext = CheckpointExt {
            wall_names: self.walls.iter().map(|w| w.name.clone()).collect(),
            wall_averages: self.walls.iter().map(|w| w.avg).collect(),
            flows: self.flows.clone(),
        };
        bincode::serialize_into(&mut out, &ext).map_err(err)?;
        Ok(out)
    }

    /// Restores a world written by [`World::save_checkpoint`] (single-threaded pool unless
    /// [`World::set_num_threads`] is called).
    pub fn load_checkpoint(bytes: &[u8]) -> Result<Self, Error> {
        if bytes.len() < 8
            || ![
                CHECKPOINT_MAGIC,
                CHECKPOINT_MAGIC_V3,
                CHECKPOINT_MAGIC_V2,
                CHECKPOINT_MAGIC_V1,
            ]
            .iter()
            .any(|m| &bytes[..8] == *m)
        {
            return Err(Error::Checkpoint(
                "not a dem checkpoint (bad magic or version)".into(),
            ));
        }
        let err = |e: bincode::Error| Error::Checkpoint(e.to_string());
        let mut rest = &bytes[8..];
        let mut w: World = bincode::deserialize_from(&mut rest).map_err(err)?;
        if &bytes[..8] == CHECKPOINT_MAGIC {
            let ext: CheckpointExt = bincode::deserialize_from(&mut rest).map_err(err)?;
            let nw = w.walls.len();
            if ext.wall_names.len() != nw || ext.wall_averages.len() != nw {
                return Err(Error::Checkpoint("inconsistent wall extension".into()));
            }
            for ((wall, name), avg) in w
                .walls
                .iter_mut()
                .zip(ext.wall_names)
                .zip(ext.wall_averages)
            {
                wall.name = name;
                wall.avg = avg;
            }
            w.flows = ext.flows;
        }
        let nl = &w.nl;
        let npairs = nl.j.len();
        let lists_ok = nl.inc.len() == npairs
            && nl.i.len() == npairs
            && nl.hist.len() == npairs
            && (nl.stat.is_empty() || nl.stat.len() == npairs)
            && nl.inc.iter().all(|&q| (q as usize) < npairs)
            && nl.inc_start.last().is_none_or(|&e| e as usize == npairs);
        if w.pc.len() != w.nm * w.nm || w.ref_x.len() != w.p.len() && w.forces_valid || !lists_ok {
            return Err(Error::Checkpoint("inconsistent checkpoint".into()));
        }
        Ok(w)
    }
}
