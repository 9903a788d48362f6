//! Several sensors' [`Pipeline`]s feeding one [`FusedTracker`]: the loop `track` runs on several
//! recordings at once.
//!
//! Takes each sensor's frames (in the sensor frame), one at a time, tagged with the sensor; gives per
//! frame the sensor's own [`FrameOutput`] (its detection, its association and the robot's contour
//! in its floor frame) and what the fused track made of it. Each sensor's pipeline detects and picks
//! the robot's candidate as on its own (its track manager does the association against clutter); the
//! fused tracker takes that candidate's contour points, brought into the world frame by the sensor's
//! extrinsics. A sensor's floor frame in the world is fixed on its first frame, when its ground plane
//! is fitted.

use super::{FusedStep, FusedTracker, FusionError, FusionSensor};
use crate::cloud::Frame;
use crate::config::Config;
use crate::eval::align::Se2;
use crate::pipeline::{FrameOutput, Pipeline, PipelineError, StageClock};
use crate::robot::RobotModel;

use super::config::Extrinsics;

/// One frame of a [`FusionPipeline`].
#[derive(Debug)]
pub struct FusedFrame {
    /// The sensor the frame came from.
    pub sensor: usize,
    /// The sensor's own pipeline output.
    pub output: FrameOutput,
    /// The sensor's floor frame in the world.
    pub world_from_floor: Se2,
    /// The fused track after the frame, or the late-frame rule's drop.
    pub fused: FusedStep,
}

/// The per-sensor pipelines and the fused tracker.
#[derive(Debug)]
pub struct FusionPipeline {
    pipelines: Vec<Pipeline>,
    extrinsics: Vec<Extrinsics>,
    /// Per sensor, once its first frame has fitted its floor: its floor frame in the world and the
    /// tilt between the fitted floor and the world's.
    floors: Vec<Option<(Se2, f64)>>,
    fused: FusedTracker,
}

impl FusionPipeline {
    /// One pipeline per `(config, extrinsics)`; the fused track takes the first configuration's
    /// tracker settings (module docs of [`crate::fusion`] for σ_m), the prior extent from `robot`.
    pub fn new(sensors: &[(Config, Extrinsics)], robot: &RobotModel) -> Result<Self, FusionError> {
        let Some((first, _)) = sensors.first() else {
            return Err(FusionError::NoSensors);
        };
        let specs: Vec<FusionSensor> = sensors
            .iter()
            .map(|(c, _)| FusionSensor {
                sigma_m_m: c.tracker.sigma_m_m,
            })
            .collect();
        Ok(Self {
            pipelines: sensors
                .iter()
                .map(|(c, _)| Pipeline::new(c, robot))
                .collect::<Result<_, _>>()?,
            extrinsics: sensors.iter().map(|(_, e)| *e).collect(),
            floors: vec![None; sensors.len()],
            fused: FusedTracker::new(&first.tracker, robot, &specs)?,
        })
    }

    /// The fused tracker (its late and taken frame counts).
    pub fn fused(&self) -> &FusedTracker {
        &self.fused
    }

    /// Sensor `sensor`'s pipeline.
    pub fn pipeline(&self, sensor: usize) -> Option<&Pipeline> {
        self.pipelines.get(sensor)
    }

    /// Per sensor, once it has had a frame: its floor frame in the world and the tilt (radians)
    /// between its fitted floor and the world's floor by its extrinsics.
    pub fn floors(&self) -> &[Option<(Se2, f64)>] {
        &self.floors
    }

    /// Sensor `sensor`'s next frame through its pipeline, then the fused tracker.
    pub fn step(
        &mut self,
        sensor: usize,
        frame: &Frame,
        clock: &mut impl StageClock,
    ) -> Result<FusedFrame, FusionStepError> {
        let Some(pipeline) = self.pipelines.get_mut(sensor) else {
            return Err(FusionStepError::Fusion(FusionError::UnknownSensor {
                sensor,
                sensors: self.pipelines.len(),
            }));
        };
        let output = pipeline
            .step(frame, clock)
            .map_err(|source| FusionStepError::Sensor { sensor, source })?;
        let (world_from_floor, _) = *self.floors[sensor]
            .get_or_insert_with(|| self.extrinsics[sensor].world_from_floor(&output.floor));
        let fused = self.fused.step(
            sensor,
            frame.stamp_s,
            &world_from_floor,
            &output.contour.points,
            &output.contour.noise,
        )?;
        Ok(FusedFrame {
            sensor,
            output,
            world_from_floor,
            fused,
        })
    }
}

/// Why a frame of a [`FusionPipeline`] failed.
#[derive(Debug, thiserror::Error)]
pub enum FusionStepError {
    /// The sensor's own pipeline.
    #[error("sensor {sensor}: {source}")]
    Sensor {
        sensor: usize,
        #[source]
        source: PipelineError,
    },
    /// The fused tracker.
    #[error(transparent)]
    Fusion(#[from] FusionError),
}
