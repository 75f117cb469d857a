//! The cell in Foxglove's schemas, written into a recording beside its samples: a [`Derive`] that
//! folds every sample into the view's model and draws it at a fixed rate of the samples' own time.

use crate::scene::Scene;
use hrc_record::{Derive, Derived};
use hrc_view::{Model, ViewConfig};

/// Draws the scene into a recording, `rate` times a second of its log time.
pub struct RecordScene {
    model: Model,
    scene: Scene,
    every_ns: u64,
    next_ns: u64,
    /// The newest log time seen, where the last scene is drawn.
    last_ns: Option<u64>,
    events_key: String,
}

/// Scenes a second in a recording: the view's default frame rate.
pub const RATE: f64 = 10.0;

impl RecordScene {
    pub fn new(config: ViewConfig, rate: f64) -> Self {
        let config_cell = config.cell.clone();
        Self {
            model: Model::new(config),
            scene: Scene::new(),
            every_ns: (1e9 / rate.clamp(0.1, 100.0)) as u64,
            next_ns: 0,
            last_ns: None,
            events_key: hrc_msgs::Keys::new(&config_cell).task_events(),
        }
    }

    /// Boxed, for [`hrc_record::RecordWriter::with_derive`].
    pub fn boxed(config: ViewConfig) -> Box<dyn Derive> {
        Box::new(Self::new(config, RATE))
    }
}

impl Derive for RecordScene {
    fn sample(&mut self, key: &str, payload: &[u8], log_time: u64, out: &mut Vec<Derived>) {
        let t = log_time as f64 * 1e-9;
        // What the model refuses it counts, as the view does; the raw channel keeps it.
        let _ = self.model.ingest(key, payload, t);
        self.last_ns = Some(self.last_ns.map_or(log_time, |l| l.max(log_time)));
        // A task event is drawn at once, so the log has it at its time and the boxes change with it.
        if log_time >= self.next_ns || key == self.events_key {
            self.next_ns = log_time.saturating_add(self.every_ns);
            self.scene.draw(&self.model.frame(t), log_time, out);
        }
    }

    /// The last scene, as the recording ends: the trial's end is in it.
    fn finish(&mut self, out: &mut Vec<Derived>) {
        if let Some(last) = self.last_ns {
            self.scene
                .draw(&self.model.frame(last as f64 * 1e-9), last, out);
        }
    }
}
