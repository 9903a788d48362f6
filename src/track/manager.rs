//! Track management: every candidate the detector accepts is offered, and one bad frame cannot
//! capture the track (`docs/tracker.md`, "Track management"; the vocabulary is Stone Soup's:
//! initiator, associator, deleter).
//!
//! Takes, frame by frame, the stamp and the offered candidates (box centre, cost, points); gives a
//! [`ManagerOutput`]: the reported robot's [`TrackOutput`] (what tracks.csv holds), its contour,
//! and the track each candidate went to. Per frame:
//! 1. **Predict** every track once (constant velocity); a track unseen for `max_coast_s`, or whose
//!    position std passes `max_position_std_m`, is deleted.
//! 2. **Gate** each track–candidate pair: the candidate's box centre within the Mahalanobis gate
//!    `d² = eᵀ (P_pos + σ_c² I)⁻¹ e ≤ gate_chi2` of the predicted centre plus the track's view
//!    offset (a one-sided view's box lies towards the sensor, [`ViewOffset`]), and, less that
//!    offset, no farther from the track's last associated position than the robot can drive
//!    (`max_speed_mps`).
//! 3. **Associate** globally (Hungarian method on d² + `cost_weight` × J of the gated pairs,
//!    [`Assigner`]), not greedily.
//! 4. **Update** each associated track with its candidate's contour. The contour gate drops points,
//!    never a detection association accepted: when most of its contour points fail the gate the
//!    track is wrong, and it is re-initialised on the candidate. A track whose speed passes 1.5 ×
//!    `max_speed_mps` is re-initialised too. A candidate with no contour point in the height band
//!    updates the centre alone, by its box centre ([`update_centre`]).
//! 5. **Initiate** a tentative track on each candidate left over outside every track's gate, or in
//!    one but farther from its centre than two robots can stand (twice the footprint radius,
//!    `robot::RobotModel::footprint_radius_m`): nearer, it is a fragment or a double of what that
//!    track follows; farther, another object. It is **confirmed** once `confirm_hits` of its last
//!    `confirm_frames` frames had a candidate, and dies unreported if it cannot be. A confirmed
//!    track that has missed for `replace_after_s` while another confirmed track is being seen is
//!    deleted.
//! 6. **Report** the robot: the confirmed track with the most associated frames since it first moved
//!    `moved_m` from where it started. Before any has moved, the one confirmed track when nothing
//!    else robot-like is in view (no other unmoved confirmed track, no tentative track seen this
//!    frame, no whole candidate that no track explains), else none (`unmoved = "alone"`; with
//!    `"lowest_cost"`, the confirmed one with the lowest mean cost): a robot that has not moved
//!    cannot be told from a static look-alike by shape alone. Until a track of the run has moved,
//!    one whose centre has shifted `start_moved_m` and beyond its covariances is starting to move,
//!    and is reported when its rivals are all confirmed tracks that are not.
//!
//! With several robots (`target.max_robots` = N > 1, [`TrackManager::with_max_robots`]) the
//! confirmed tracks are ranked by the same rule and the first N are reported, each with its id
//! ([`ManagerOutput::reported`]); the first is the one a single-robot run would report. A confirmed
//! track unseen for `replace_after_s` is deleted only while N other confirmed tracks are being seen
//! (N = 1: "another"), so that one robot cannot end another's track.
//!
//! Track ids count up from 1 and are never reused.

use nalgebra::{Matrix2, Vector2};

use super::TrackError;
use super::assign::Assigner;
use super::contour::{Contour, ContourExtractor};
use super::iekf::{IekfOptions, update_centre, update_with_noise};
use super::model::{Estimate, Model, predict};
use super::tracker::{Facing, TrackOutput, TrackStatus, advance_clock};
use super::view::{ViewOffset, max_view_offset_m};
use crate::config::{TrackerConfig, Unmoved};
use crate::geometry::FloorFrame;
use crate::robot::RobotModel;

/// One candidate offered to the manager.
#[derive(Debug, Clone, Copy)]
pub struct Offer<'a> {
    /// The candidate's box centre, horizontally in the floor frame, in metres.
    pub centre_m: [f64; 2],
    /// Its detection cost J.
    pub cost: f64,
    /// Its points, in the sensor frame.
    pub points: &'a [[f32; 3]],
    /// Their times from the frame's stamp, when the cloud has them ([`crate::PointCloud::times`]).
    pub times: Option<&'a [f32]>,
    /// A part of the robot, not all of it: it costs more than γ3 but fits inside the robot
    /// ([`crate::Candidate::may_be_part`]). It may update a confirmed track whose gate it lies in
    /// when its contour agrees with the track's, and nothing else: it starts, confirms and
    /// re-initialises no track, and its cost is not in the track's mean.
    pub part: bool,
}

/// Where a track stands in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TrackStage {
    /// Not yet confirmed: never reported.
    Tentative,
    /// Confirmed: may be reported as the robot.
    Confirmed,
}

/// A track's state as the manager keeps it.
#[derive(Debug, Clone)]
pub struct ManagedTrack {
    /// Never reused.
    pub id: u64,
    pub estimate: Estimate,
    pub stage: TrackStage,
    /// Associated with a candidate this frame.
    pub associated: bool,
    /// Updated by the filter this frame (an associated candidate with no contour point in the
    /// height band is seen but cannot update the estimate).
    pub updated: bool,
    /// Frames since the track started (1 in its first frame).
    pub age_frames: usize,
    /// Associated frames in all.
    pub hits: usize,
    /// Associated frames since the track first moved `moved_m` (0 until it has).
    pub hits_since_moved: usize,
    /// Has moved `moved_m` from where it started.
    pub moved: bool,
    /// Before anything in the run has moved: its centre has left where it started by
    /// `start_moved_m` and by more than its covariances explain.
    pub starting: bool,
    /// The mean cost J of its associated candidates.
    pub mean_cost: f64,
    /// Bit k: associated k frames ago (bit 0: this frame).
    recent: u64,
    /// Associated frames whose candidate was the whole robot (not a part): the mean cost's count.
    whole_hits: usize,
    start_m: Vector2<f64>,
    /// The position covariance where it started.
    start_cov: Matrix2<f64>,
    last_hit_s: f64,
    last_hit_m: Vector2<f64>,
    /// Where its whole candidate's box centre lay from its centre at the last contour update,
    /// along the sensor's ray (bounded): the offset of the view the sensor has of the robot
    /// ([`ViewOffset`]).
    view_offset: ViewOffset,
    cost_sum: f64,
    facing: Facing,
}

/// One reported track of a frame.
#[derive(Debug)]
pub struct ReportedTrack {
    /// Its output, as tracks.csv writes it (with its id).
    pub track: TrackOutput,
    /// The offer associated with it this frame.
    pub offer: Option<usize>,
}

/// What the manager gives for one frame.
#[derive(Debug)]
pub struct ManagerOutput {
    /// The reported robot, as a single-track tracker would give it (status `None` when no track is
    /// confirmed).
    pub track: TrackOutput,
    /// The reported robot's id.
    pub reported_id: Option<u64>,
    /// The offer associated with the reported robot this frame.
    pub reported_offer: Option<usize>,
    /// The reported robot's contour points this frame (empty when it was not associated).
    pub contour: Contour,
    /// Per offer: the id of the track it was associated with or started.
    pub associations: Vec<Option<u64>>,
    /// Every reported track, in rank order (at most `max_robots`; the first is `track`, when there
    /// is one).
    pub reported: Vec<ReportedTrack>,
}

/// The track manager: the model, the tracks, the next id and the last stamp.
#[derive(Debug, Clone)]
pub struct TrackManager {
    config: TrackerConfig,
    model: Model,
    options: IekfOptions,
    tracks: Vec<ManagedTrack>,
    next_id: u64,
    last_stamp_s: Option<f64>,
    /// The ids reported last frame, in rank order.
    reported: Vec<u64>,
    /// How many confirmed tracks are reported (`target.max_robots`).
    max_robots: usize,
    /// Two robots' centres are never closer than this (twice the footprint radius).
    min_separation_m: f64,
    /// No view of the robot has its box centre farther than this from the centre
    /// (`view::max_view_offset_m` of its footprint): the bound on a track's view offset.
    max_view_offset_m: f64,
    /// A track of this run has moved `moved_m`: the start phase, where a static object's view
    /// changes only by noise, is over.
    anything_moved: bool,
    assigner: Assigner,
    costs: Vec<Option<f64>>,
    assigned: Vec<Option<usize>>,
    contour: ContourExtractor,
}

/// An update's outcome for the frame's output.
#[derive(Debug, Default)]
struct Step {
    iterations: usize,
    converged: bool,
    points_used: usize,
    started: bool,
    failure: Option<TrackError>,
    contour: Contour,
    /// A part offer the track did not take (its contour disagreed, or the update failed).
    rejected: bool,
}

impl TrackManager {
    /// A manager for `config` (validated here) with the prior extent from `robot`.
    pub fn new(config: &TrackerConfig, robot: &RobotModel) -> Result<Self, TrackError> {
        let model = Model::new(config, robot)?;
        Ok(Self {
            max_view_offset_m: max_view_offset_m(&robot.footprint(64)),
            model,
            options: IekfOptions::from_config(config),
            config: config.clone(),
            tracks: Vec::new(),
            next_id: 1,
            last_stamp_s: None,
            reported: Vec::new(),
            max_robots: 1,
            min_separation_m: 2.0 * robot.footprint_radius_m(),
            anything_moved: false,
            assigner: Assigner::default(),
            costs: Vec::new(),
            assigned: Vec::new(),
            contour: ContourExtractor::new(config, robot),
        })
    }

    /// Reports up to `n` confirmed tracks per frame (`target.max_robots`; at least 1, the default).
    pub fn with_max_robots(mut self, n: usize) -> Self {
        self.max_robots = n.max(1);
        self
    }

    /// How many confirmed tracks are reported per frame.
    pub fn max_robots(&self) -> usize {
        self.max_robots
    }

    /// The filter's model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The live tracks, tentative ones included, oldest first.
    pub fn tracks(&self) -> &[ManagedTrack] {
        &self.tracks
    }

    /// Advances to the frame at `stamp_s` with the offered candidates.
    ///
    /// Errors: a non-finite stamp, or a stamp before the previous frame's (both name the frame).
    /// Filter failures re-initialise or end the track concerned and are reported in the output when
    /// they concern the reported robot.
    pub fn step(
        &mut self,
        frame: usize,
        stamp_s: f64,
        offers: &[Offer],
        floor: &FloorFrame,
    ) -> Result<ManagerOutput, TrackError> {
        advance_clock(&mut self.last_stamp_s, frame, stamp_s)?;
        let mut failure = self.predict_all(stamp_s);
        let sensor_m = floor.sensor_xy();
        self.associate(stamp_s, offers, &sensor_m);

        let mut associations = vec![None; offers.len()];
        // The update of every associated track this frame, by id.
        let mut steps: Vec<(u64, Step)> = Vec::new();
        for i in 0..self.tracks.len() {
            let Some(j) = self.assigned[i] else { continue };
            let step = self.update_track(i, &offers[j], stamp_s, floor);
            if step.rejected {
                continue;
            }
            associations[j] = Some(self.tracks[i].id);
            steps.push((self.tracks[i].id, step));
        }
        for (j, offer) in offers.iter().enumerate() {
            if associations[j].is_none()
                && !offer.part
                && self.tracks.len() < self.config.manager.max_tracks
                && !self.in_a_gate(offer, &sensor_m)
            {
                let mut step = Step::default();
                associations[j] = self.initiate(offer, stamp_s, floor, &mut step);
                if let Some(id) = associations[j] {
                    steps.push((id, step));
                }
            }
        }
        // Whole candidates no track explains (outside every gate, and none could start on them:
        // no contour point in the height band, or no room for a track) may be the robot too.
        let unexplained = offers
            .iter()
            .zip(&associations)
            .filter(|(o, a)| a.is_none() && !o.part && !self.in_a_gate(o, &sensor_m))
            .count();
        self.confirm_and_delete(stamp_s);
        for t in &mut self.tracks {
            t.facing.observe(&t.estimate, &self.config);
        }
        self.anything_moved |= self.tracks.iter().any(|t| t.moved);
        let robots = self.pick_robots(unexplained);
        let robot = robots.first().copied();
        let mut step = take_step(&mut steps, robot);
        if robot.is_some() && robot == self.reported.first().copied() {
            failure = failure.or(step.failure.take());
        }
        let mut out = self.report(frame, stamp_s, robot, step, failure, &associations);
        for &id in robots.iter().skip(1) {
            let step = take_step(&mut steps, Some(id));
            out.reported
                .push(self.reported_track(frame, stamp_s, id, &step, &associations));
        }
        self.reported = robots;
        Ok(out)
    }

    /// Predicts every track to `stamp_s` and deletes the lost ones; returns the reported robot's
    /// filter failure, if its prediction failed.
    fn predict_all(&mut self, stamp_s: f64) -> Option<TrackError> {
        let (model, config, reported) = (&self.model, &self.config, self.reported.first().copied());
        let mut failure = None;
        self.tracks.retain_mut(|t| {
            let lost = stamp_s - t.last_hit_s > config.max_coast_s;
            let predicted =
                predict(&t.estimate, stamp_s - t.estimate.stamp_s, model).and_then(|e| {
                    if e.is_finite() {
                        Ok(e)
                    } else {
                        Err(TrackError::NonFinite { what: "estimate" })
                    }
                });
            match predicted {
                Ok(e) if !lost && e.pos_std_m() <= config.max_position_std_m => {
                    t.estimate = e;
                    t.associated = false;
                    t.updated = false;
                    t.age_frames += 1;
                    t.recent <<= 1;
                    true
                }
                Ok(_) => false,
                Err(e) => {
                    if Some(t.id) == reported {
                        failure = Some(e);
                    }
                    false
                }
            }
        });
        failure
    }

    /// Fills `assigned` (per track: its offer) by global assignment on the gated costs.
    fn associate(&mut self, stamp_s: f64, offers: &[Offer], sensor_m: &Vector2<f64>) {
        let m = &self.config.manager;
        self.costs.clear();
        for t in &self.tracks {
            // Where the track's candidate's box centre should lie.
            let offset = t.view_offset.at(sensor_m, &t.estimate.position());
            let p = t.estimate.position() + offset;
            let s = t.estimate.pos_cov() + Matrix2::identity() * m.centre_std_m.powi(2);
            let s_inv = s.try_inverse();
            let reach_m = m.max_speed_mps * (stamp_s - t.last_hit_s) + m.speed_margin_m;
            let takes_parts = m.parts && t.stage == TrackStage::Confirmed;
            self.costs.extend(offers.iter().map(|o| {
                if o.part && !takes_parts {
                    return None;
                }
                let z = Vector2::new(o.centre_m[0], o.centre_m[1]);
                let e = z - p;
                let d2 = s_inv.map(|si| (e.transpose() * si * e)[(0, 0)])?;
                let reachable = (z - offset - t.last_hit_m).norm() <= reach_m;
                (d2 <= m.gate_chi2 && reachable).then_some(d2 + m.cost_weight * o.cost)
            }));
        }
        // A miss costs as much as the dearest pair the gate admits.
        let max_cost = self.costs.iter().flatten().fold(0.0, |a: f64, &c| a.max(c));
        self.assigner.assign(
            &self.costs,
            self.tracks.len(),
            offers.len(),
            max_cost + 1.0,
            &mut self.assigned,
        );
    }

    /// Does `offer` lie in the gate of a live track, nearer its centre than two robots can stand
    /// (a fragment or a double of what it tracks; farther, it is another object)?
    fn in_a_gate(&self, offer: &Offer, sensor_m: &Vector2<f64>) -> bool {
        let m = &self.config.manager;
        let z = Vector2::new(offer.centre_m[0], offer.centre_m[1]);
        self.tracks.iter().any(|t| {
            let s = t.estimate.pos_cov() + Matrix2::identity() * m.centre_std_m.powi(2);
            let p = t.estimate.position();
            let e = z - p - t.view_offset.at(sensor_m, &p);
            let another_object_fits = e.norm() >= self.min_separation_m;
            !another_object_fits
                && s.try_inverse()
                    .is_some_and(|si| (e.transpose() * si * e)[(0, 0)] <= m.gate_chi2)
        })
    }

    /// Updates track `i` with its associated offer (re-initialising it when the contour disowns
    /// it, the filter fails, or the speed is implausible).
    fn update_track(&mut self, i: usize, offer: &Offer, stamp_s: f64, floor: &FloorFrame) -> Step {
        let t = &self.tracks[i];
        let gated = self.contour.extract(
            offer.points,
            offer.times,
            floor,
            Some((&t.estimate, &self.model)),
        );
        let mut step = Step::default();
        let wrong_track = gated.bins > 0 && 2 * gated.gated_out > gated.bins;
        let updated = if wrong_track || gated.points.is_empty() {
            None
        } else {
            match update_with_noise(
                &t.estimate,
                &gated.points,
                &gated.noise,
                &self.model,
                &self.options,
            ) {
                Ok(up) if up.estimate.is_finite() => Some(up),
                Ok(_) => {
                    step.failure = Some(TrackError::NonFinite { what: "estimate" });
                    None
                }
                Err(e) => {
                    step.failure = Some(e);
                    None
                }
            }
        };
        let max_speed = 1.5 * self.config.manager.max_speed_mps;
        let estimate = match updated {
            Some(up) if up.estimate.velocity().norm() <= max_speed => {
                step.iterations = up.iterations;
                step.converged = up.converged;
                step.points_used = up.points_used;
                step.contour = gated;
                Some(up.estimate)
            }
            // A part that the track's contour disowns, or that gives no usable update, is not the
            // track's: it is left, and the track coasts.
            _ if offer.part => {
                return Step {
                    rejected: true,
                    ..Step::default()
                };
            }
            _ => {
                // The track is wrong, not the detection: start it again on the candidate.
                let restarted = self.start_estimate(offer, stamp_s, floor, &mut step);
                step.started = restarted.is_some();
                restarted
            }
        };
        // Without a usable contour (no point in the height band: its lower part hidden) the
        // candidate is still the track's detection, and its box centre less the view's offset
        // updates the centre with the gate's centre std; a coasting track would drift on its
        // velocity (a robot that stops).
        let sensor_m = floor.sensor_xy();
        let z = Vector2::new(offer.centre_m[0], offer.centre_m[1]);
        let from_contour = estimate.is_some();
        let estimate = estimate.or_else(|| {
            let t = &self.tracks[i];
            let p = t.estimate.position();
            let centre = z - t.view_offset.at(&sensor_m, &p);
            update_centre(&t.estimate, &centre, self.config.manager.centre_std_m).ok()
        });
        let t = &mut self.tracks[i];
        if let Some(e) = estimate {
            t.estimate = e;
            t.updated = true;
        }
        // A restart's jump to another candidate is not motion: a track that has not yet moved
        // starts again where it was re-initialised (else a static object's track that jumps between
        // its fragments would count as having moved).
        if step.started && !t.moved {
            t.start_m = t.estimate.position();
            t.start_cov = t.estimate.pos_cov();
        }
        // A part's box is not the whole view's: only a whole candidate's contour update says where
        // the view's box centre lies.
        if from_contour && !offer.part {
            t.view_offset = ViewOffset::of(
                &sensor_m,
                &z,
                &t.estimate.position(),
                self.max_view_offset_m,
            );
        }
        t.record_hit(
            offer,
            stamp_s,
            self.config.manager.moved_m,
            self.config.manager.start_moved_m,
        );
        step
    }

    /// A new estimate from the offer's ungated contour: the prior extent, the centre corrected for
    /// the one-sided view, velocity 0, then one update.
    fn start_estimate(
        &self,
        offer: &Offer,
        stamp_s: f64,
        floor: &FloorFrame,
        step: &mut Step,
    ) -> Option<Estimate> {
        let contour = self.contour.extract(offer.points, offer.times, floor, None);
        let initial = self
            .model
            .initial_estimate(stamp_s, &contour.points, &self.config)?;
        match update_with_noise(
            &initial,
            &contour.points,
            &contour.noise,
            &self.model,
            &self.options,
        ) {
            Ok(up) if up.estimate.is_finite() => {
                step.iterations = up.iterations;
                step.converged = up.converged;
                step.points_used = up.points_used;
                step.contour = contour;
                Some(up.estimate)
            }
            Ok(_) => {
                step.failure
                    .get_or_insert(TrackError::NonFinite { what: "estimate" });
                None
            }
            Err(e) => {
                step.failure.get_or_insert(e);
                None
            }
        }
    }

    /// Starts a tentative track on an offer no track took; returns its id.
    fn initiate(
        &mut self,
        offer: &Offer,
        stamp_s: f64,
        floor: &FloorFrame,
        step: &mut Step,
    ) -> Option<u64> {
        let estimate = self.start_estimate(offer, stamp_s, floor, step)?;
        step.started = true;
        let id = self.next_id;
        self.next_id += 1;
        let start_m = estimate.position();
        let start_cov = estimate.pos_cov();
        let sensor_m = floor.sensor_xy();
        let z = Vector2::new(offer.centre_m[0], offer.centre_m[1]);
        let mut t = ManagedTrack {
            id,
            estimate,
            stage: TrackStage::Tentative,
            associated: false,
            updated: true,
            age_frames: 1,
            hits: 0,
            hits_since_moved: 0,
            moved: false,
            starting: false,
            mean_cost: 0.0,
            recent: 0,
            whole_hits: 0,
            start_m,
            start_cov,
            last_hit_s: stamp_s,
            last_hit_m: start_m,
            view_offset: ViewOffset::of(&sensor_m, &z, &start_m, self.max_view_offset_m),
            cost_sum: 0.0,
            facing: Facing::default(),
        };
        t.record_hit(
            offer,
            stamp_s,
            self.config.manager.moved_m,
            self.config.manager.start_moved_m,
        );
        self.tracks.push(t);
        Some(id)
    }

    /// Confirms tentative tracks with M of their last N frames associated, deletes those that can no
    /// longer be, and deletes confirmed tracks replaced by another.
    fn confirm_and_delete(&mut self, stamp_s: f64) {
        let m = &self.config.manager;
        let window = if m.confirm_frames >= 64 {
            u64::MAX
        } else {
            (1u64 << m.confirm_frames) - 1
        };
        for t in &mut self.tracks {
            if t.stage == TrackStage::Tentative
                && (t.recent & window).count_ones() as usize >= m.confirm_hits
            {
                t.stage = TrackStage::Confirmed;
            }
        }
        // Replaced: as many other confirmed tracks are being seen as there are robots.
        let max_robots = self.max_robots;
        let another_seen = |id: u64, tracks: &[ManagedTrack]| {
            tracks
                .iter()
                .filter(|o| o.id != id && o.stage == TrackStage::Confirmed && o.associated)
                .count()
                >= max_robots
        };
        let keep: Vec<bool> = self
            .tracks
            .iter()
            .map(|t| match t.stage {
                TrackStage::Tentative => t.age_frames < m.confirm_frames,
                TrackStage::Confirmed => {
                    t.associated
                        || stamp_s - t.last_hit_s < m.replace_after_s
                        || !another_seen(t.id, &self.tracks)
                }
            })
            .collect();
        let mut k = keep.iter();
        self.tracks
            .retain(|_| *k.next().expect("one flag per track"));
    }

    /// The reported robots, best first, at most `max_robots`: the confirmed tracks that have moved,
    /// most associated frames since they moved first, then those that have not, lowest mean cost
    /// first — these only while they do not outnumber the places left (`unmoved = "alone"`). The
    /// first is the single-robot rule's robot.
    fn pick_robots(&self, unexplained: usize) -> Vec<u64> {
        let mut confirmed: Vec<&ManagedTrack> = self
            .tracks
            .iter()
            .filter(|t| t.stage == TrackStage::Confirmed)
            .collect();
        // Ties keep the order of `max_by` in the single-robot rule: the later track wins.
        confirmed.reverse();
        confirmed.sort_by(|a, b| {
            b.moved
                .cmp(&a.moved)
                .then_with(|| {
                    if a.moved && b.moved {
                        b.hits_since_moved.cmp(&a.hits_since_moved)
                    } else {
                        std::cmp::Ordering::Equal
                    }
                })
                .then_with(|| a.mean_cost.total_cmp(&b.mean_cost))
        });
        // Unmoved tracks fill the places the moved ones leave only when they do not outnumber
        // them (with `unmoved = "alone"`): more, and shape alone cannot say which is a robot.
        let moved = confirmed.iter().filter(|t| t.moved).count();
        let free = self.max_robots.saturating_sub(moved);
        // The rivals for the free places: the unmoved confirmed tracks, the tentative tracks seen
        // this frame and the whole candidates no track explains.
        let tentative = self
            .tracks
            .iter()
            .filter(|t| t.stage == TrackStage::Tentative && t.associated)
            .count();
        let ambiguous = confirmed.len() - moved + tentative + unexplained > free;
        if !(ambiguous && self.config.manager.unmoved == Unmoved::Alone) {
            return confirmed
                .iter()
                .take(self.max_robots)
                .map(|t| t.id)
                .collect();
        }
        // Before anything has moved, the unmoved tracks starting to move fill the free places when
        // every rival is a confirmed track and they do not outnumber the places.
        let starting = confirmed.iter().filter(|t| !t.moved && t.starting).count();
        if !self.anything_moved && tentative + unexplained == 0 && (1..=free).contains(&starting) {
            return confirmed
                .iter()
                .filter(|t| t.moved || t.starting)
                .map(|t| t.id)
                .collect();
        }
        confirmed
            .iter()
            .take(moved.min(self.max_robots))
            .map(|t| t.id)
            .collect()
    }

    /// The output of reported track `id` (not the first) with its update `step` of this frame.
    fn reported_track(
        &self,
        frame: usize,
        stamp_s: f64,
        id: u64,
        step: &Step,
        associations: &[Option<u64>],
    ) -> ReportedTrack {
        let mut out = TrackOutput::none(frame, stamp_s);
        let mut offer = None;
        if let Some(t) = self.tracks.iter().find(|t| t.id == id) {
            self.fill(&mut out, t, step);
            out.started = !self.reported.contains(&id) || step.started;
            if t.associated {
                offer = associations.iter().position(|a| *a == Some(id));
            }
        }
        ReportedTrack { track: out, offer }
    }

    /// Fills `out` with track `t`'s status, estimate and heading, and its update `step`.
    fn fill(&self, out: &mut TrackOutput, t: &ManagedTrack, step: &Step) {
        out.status = if t.updated {
            TrackStatus::Tracking
        } else {
            TrackStatus::Coasting
        };
        out.heading_rad = Some(t.facing.heading(&t.estimate));
        out.estimate = Some(t.estimate.clone());
        out.track_id = Some(t.id);
        if t.updated {
            out.iterations = step.iterations;
            out.converged = step.converged;
            out.points_used = step.points_used;
        }
    }

    /// The frame's output for the reported `robot`, with its update `step` of this frame.
    fn report(
        &mut self,
        frame: usize,
        stamp_s: f64,
        robot: Option<u64>,
        step: Step,
        failure: Option<TrackError>,
        associations: &[Option<u64>],
    ) -> ManagerOutput {
        let previous = self.reported.first().copied();
        let mut out = TrackOutput {
            failure,
            ..TrackOutput::none(frame, stamp_s)
        };
        let mut contour = Contour::default();
        let mut reported_offer = None;
        let mut reported = Vec::new();
        if let Some(t) = self.tracks.iter().find(|t| Some(t.id) == robot) {
            self.fill(&mut out, t, &step);
            out.started = previous != robot || step.started;
            if t.updated {
                contour = step.contour;
            }
            if t.associated {
                reported_offer = associations.iter().position(|a| *a == robot);
            }
            let mut first = TrackOutput::none(frame, stamp_s);
            self.fill(&mut first, t, &Step::default());
            (
                first.iterations,
                first.converged,
                first.points_used,
                first.started,
            ) = (out.iterations, out.converged, out.points_used, out.started);
            reported.push(ReportedTrack {
                track: first,
                offer: reported_offer,
            });
        }
        ManagerOutput {
            track: out,
            reported_id: robot,
            reported_offer,
            contour,
            associations: associations.to_vec(),
            reported,
        }
    }
}

/// χ²₂ at 99.9 %: a shift of the centre this far in its own covariance's metric is not noise.
const START_MOVED_CHI2: f64 = 13.82;

/// Takes the update of track `id` out of this frame's `steps` (a default step when it had none).
fn take_step(steps: &mut Vec<(u64, Step)>, id: Option<u64>) -> Step {
    match steps.iter().position(|(i, _)| Some(*i) == id) {
        Some(k) => steps.swap_remove(k).1,
        None => Step::default(),
    }
}

impl ManagedTrack {
    /// Records an association with `offer` at `stamp_s`.
    fn record_hit(&mut self, offer: &Offer, stamp_s: f64, moved_m: f64, start_moved_m: f64) {
        self.associated = true;
        self.recent |= 1;
        self.hits += 1;
        if !offer.part {
            self.whole_hits += 1;
            self.cost_sum += offer.cost;
            self.mean_cost = self.cost_sum / self.whole_hits as f64;
        }
        self.last_hit_s = stamp_s;
        self.last_hit_m = self.estimate.position();
        let shift = self.last_hit_m - self.start_m;
        if !self.moved && shift.norm() >= moved_m {
            self.moved = true;
        }
        if !self.moved && start_moved_m > 0.0 && shift.norm() >= start_moved_m {
            let s = self.start_cov + self.estimate.pos_cov();
            self.starting |= s
                .try_inverse()
                .is_some_and(|si| (shift.transpose() * si * shift)[(0, 0)] >= START_MOVED_CHI2);
        }
        if self.moved {
            self.hits_since_moved += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Plane;
    use nalgebra::Vector3;

    /// Cube 1 convention, floor at z = −1: floor (x, y, z) is sensor (−y, x, z − 1).
    fn floor() -> FloorFrame {
        let plane = Plane::from_coefficients([0.0, 0.0, 1.0, 1.0]).unwrap();
        FloorFrame::new(&plane, &Vector3::y()).unwrap()
    }

    /// The sensor-facing half of a 0.17 m cylinder at floor (x, y), at bumper height.
    fn robot_points(x: f64, y: f64) -> Vec<[f32; 3]> {
        let towards = (-y).atan2(-x);
        (0..40)
            .map(|i| {
                let a = towards + std::f64::consts::FRAC_PI_2 * (i as f64 / 39.0 * 2.0 - 1.0);
                let (px, py) = (x + 0.17 * a.cos(), y + 0.17 * a.sin());
                [(-py) as f32, px as f32, (0.05 - 1.0) as f32]
            })
            .collect()
    }

    struct Scene {
        points: Vec<(Vec<[f32; 3]>, [f64; 2], f64)>,
    }

    impl Scene {
        fn at(objects: &[([f64; 2], f64)]) -> Self {
            Self {
                points: objects
                    .iter()
                    .map(|&(c, cost)| (robot_points(c[0], c[1]), c, cost))
                    .collect(),
            }
        }

        fn offers(&self) -> Vec<Offer<'_>> {
            self.points
                .iter()
                .map(|(p, c, cost)| Offer {
                    centre_m: *c,
                    cost: *cost,
                    points: p,
                    times: None,
                    part: false,
                })
                .collect()
        }
    }

    fn manager() -> TrackManager {
        manager_with(&TrackerConfig::default())
    }

    fn manager_with(config: &TrackerConfig) -> TrackManager {
        TrackManager::new(config, &RobotModel::turtlebot4()).unwrap()
    }

    /// Offers of `scene` with the `parts` (by index) marked as parts of the robot.
    fn with_parts<'a>(scene: &'a Scene, parts: &[usize]) -> Vec<Offer<'a>> {
        let mut offers = scene.offers();
        for &k in parts {
            offers[k].part = true;
        }
        offers
    }

    /// The points of `robot_points` lifted 0.3 m: above the TurtleBot 4's outermost band, as when
    /// something low hides the robot's lower part.
    fn top_points(x: f64, y: f64) -> Vec<[f32; 3]> {
        robot_points(x, y)
            .into_iter()
            .map(|p| [p[0], p[1], p[2] + 0.3])
            .collect()
    }

    #[test]
    fn a_detection_without_a_contour_updates_the_centre() {
        // A confirmed track driving +x at 0.2 m/s; then the robot stops and only its top is seen.
        let mut m = manager();
        for k in 0..10 {
            let one = Scene::at(&[([2.0 + 0.02 * k as f64, 0.0], 0.2)]);
            m.step(k, k as f64 * 0.1, &one.offers(), &floor()).unwrap();
        }
        let stop = [2.18, 0.0];
        let points = top_points(stop[0], stop[1]);
        for k in 10..30 {
            let offer = Offer {
                centre_m: stop,
                cost: 0.2,
                points: &points,
                times: None,
                part: false,
            };
            let out = m.step(k, k as f64 * 0.1, &[offer], &floor()).unwrap();
            assert_eq!(out.associations, [Some(1)], "frame {k}");
        }
        // Coasting on its velocity it would be 0.4 m on by now; the centre updates hold it near
        // where the robot stopped (within the box centre's std, `centre_std_m` = 0.1 m).
        let t = &m.tracks()[0];
        assert!(t.updated);
        let e = (t.estimate.position() - Vector2::new(stop[0], stop[1])).norm();
        assert!(e < 0.05, "{e} m from where it stopped");
        assert!(
            t.estimate.velocity().norm() < 0.05,
            "{}",
            t.estimate.velocity()
        );
    }

    #[test]
    fn an_unmoved_track_is_not_reported_beside_a_tentative_one_or_an_unexplained_candidate() {
        let mut m = manager();
        let one = Scene::at(&[([2.0, 0.0], 0.2)]);
        for k in 0..4 {
            m.step(k, k as f64 * 0.1, &one.offers(), &floor()).unwrap();
        }
        assert_eq!(
            m.step(4, 0.4, &one.offers(), &floor()).unwrap().reported_id,
            Some(1)
        );
        // A second look-alike appears 1 m away: its track is tentative, and the two cannot be told
        // apart before either moves.
        let two = Scene::at(&[([2.0, 0.0], 0.2), ([2.0, 1.0], 0.2)]);
        let out = m.step(5, 0.5, &two.offers(), &floor()).unwrap();
        assert_eq!(out.associations, [Some(1), Some(2)]);
        assert_eq!(out.reported_id, None);
        // A whole candidate no track can start on (no contour point in the band) is a rival too.
        let mut m = manager();
        for k in 0..5 {
            m.step(k, k as f64 * 0.1, &one.offers(), &floor()).unwrap();
        }
        let top = top_points(2.0, 1.0);
        let mut offers = one.offers();
        offers.push(Offer {
            centre_m: [2.0, 1.0],
            cost: 0.2,
            points: &top,
            times: None,
            part: false,
        });
        let out = m.step(5, 0.5, &offers, &floor()).unwrap();
        assert_eq!(out.associations, [Some(1), None]);
        assert_eq!(out.reported_id, None);
    }

    #[test]
    fn a_part_starts_no_track_and_does_not_confirm_one() {
        let mut m = manager();
        let part = Scene::at(&[([2.0, 0.0], 1.6)]);
        for k in 0..4 {
            let out = m
                .step(k, k as f64 * 0.1, &with_parts(&part, &[0]), &floor())
                .unwrap();
            assert_eq!(out.associations, [None], "frame {k}");
        }
        assert!(m.tracks().is_empty());
        // A tentative track (one whole frame) does not take a part either, so it dies unconfirmed.
        let whole = Scene::at(&[([2.0, 0.0], 0.2)]);
        m.step(4, 0.4, &whole.offers(), &floor()).unwrap();
        for k in 5..8 {
            let out = m
                .step(k, k as f64 * 0.1, &with_parts(&part, &[0]), &floor())
                .unwrap();
            assert_eq!(out.associations, [None], "frame {k}");
        }
        assert!(m.tracks().is_empty(), "{:?}", m.tracks());
    }

    #[test]
    fn a_part_updates_a_confirmed_track_without_moving_its_mean_cost() {
        let mut m = manager();
        let whole = Scene::at(&[([2.0, 0.0], 0.2)]);
        for k in 0..4 {
            m.step(k, k as f64 * 0.1, &whole.offers(), &floor())
                .unwrap();
        }
        let part = Scene::at(&[([2.0, 0.0], 1.6)]);
        let out = m.step(4, 0.4, &with_parts(&part, &[0]), &floor()).unwrap();
        assert_eq!(out.associations, [Some(1)]);
        assert_eq!(out.reported_offer, Some(0));
        assert_eq!(out.track.status, TrackStatus::Tracking);
        let t = &m.tracks()[0];
        assert_eq!((t.hits, t.mean_cost), (5, 0.2));
        // Beside a whole candidate in the same gate, the part is not taken.
        let both = Scene::at(&[([2.0, 0.0], 0.2), ([2.05, 0.0], 1.6)]);
        let out = m.step(5, 0.5, &with_parts(&both, &[1]), &floor()).unwrap();
        assert_eq!(out.associations, [Some(1), None]);
        // With `parts` off, a part reaches no track.
        let mut config = TrackerConfig::default();
        config.manager.parts = false;
        let mut m = manager_with(&config);
        for k in 0..4 {
            m.step(k, k as f64 * 0.1, &whole.offers(), &floor())
                .unwrap();
        }
        let out = m.step(4, 0.4, &with_parts(&part, &[0]), &floor()).unwrap();
        assert_eq!(out.associations, [None]);
        assert_eq!(out.track.status, TrackStatus::Coasting);
    }

    #[test]
    fn a_part_the_contour_disowns_is_left_and_the_track_coasts() {
        let mut m = manager();
        let whole = Scene::at(&[([2.0, 0.0], 0.2)]);
        for k in 0..4 {
            m.step(k, k as f64 * 0.1, &whole.offers(), &floor())
                .unwrap();
        }
        let before = m.tracks()[0].estimate.position();
        // A part whose box centre is in the gate but whose points lie 0.5 m behind the robot's
        // outline: a whole candidate there would re-initialise the track; a part is left.
        let mut part = Scene::at(&[([2.0, 0.0], 1.6)]);
        part.points[0].0 = robot_points(2.7, 0.0);
        let out = m.step(4, 0.4, &with_parts(&part, &[0]), &floor()).unwrap();
        assert_eq!(out.associations, [None]);
        assert_eq!(out.track.status, TrackStatus::Coasting);
        assert_eq!(out.reported_offer, None);
        let t = &m.tracks()[0];
        assert_eq!(t.hits, 4);
        assert!((t.estimate.position() - before).norm() < 0.01);
    }

    #[test]
    fn no_candidates_no_track_and_bad_stamps_are_errors() {
        let mut m = manager();
        let out = m.step(0, 0.0, &[], &floor()).unwrap();
        assert_eq!(out.track.status, TrackStatus::None);
        assert!(out.reported_id.is_none() && out.associations.is_empty());
        assert!(matches!(
            m.step(1, f64::NAN, &[], &floor()),
            Err(TrackError::InvalidStamp { .. })
        ));
        assert!(matches!(
            m.step(1, -1.0, &[], &floor()),
            Err(TrackError::TimeWentBackwards { .. })
        ));
    }

    #[test]
    fn a_track_is_confirmed_after_m_of_n_and_a_lone_frame_dies_unreported() {
        let mut m = manager();
        let robot = Scene::at(&[([2.0, 0.0], 0.2)]);
        // Frames 0 and 1: tentative, not reported; frame 2: 3 of 3, confirmed.
        for k in 0..3 {
            let out = m
                .step(k, k as f64 * 0.1, &robot.offers(), &floor())
                .unwrap();
            assert_eq!(out.associations, [Some(1)], "frame {k}");
            let confirmed = k + 1 >= m.config.manager.confirm_hits;
            assert_eq!(out.track.status.has_track(), confirmed, "frame {k}");
        }
        assert_eq!(m.tracks()[0].stage, TrackStage::Confirmed);
        // A one-frame flash of clutter far away starts a tentative track that dies within N. In
        // its frame the unmoved track is not reported: two robot-like objects are in view.
        let flash = Scene::at(&[([2.0, 0.0], 0.2), ([3.5, 1.5], 0.3)]);
        let out = m.step(3, 0.3, &flash.offers(), &floor()).unwrap();
        assert_eq!(out.associations, [Some(1), Some(2)]);
        assert_eq!(out.reported_id, None);
        for k in 4..8 {
            m.step(k, k as f64 * 0.1, &robot.offers(), &floor())
                .unwrap();
        }
        assert_eq!(m.tracks().len(), 1, "{:?}", m.tracks());
        assert_eq!(m.tracks()[0].id, 1);
        // Ids are never reused: the next new track is 3.
        let out = m.step(8, 0.8, &flash.offers(), &floor()).unwrap();
        assert_eq!(out.associations, [Some(1), Some(3)]);
    }

    #[test]
    fn a_jump_faster_than_the_robot_drives_is_not_associated() {
        let mut m = manager();
        for k in 0..4 {
            let robot = Scene::at(&[([2.0, 0.0], 0.2)]);
            m.step(k, k as f64 * 0.1, &robot.offers(), &floor())
                .unwrap();
        }
        // 0.4 m in 0.1 s (4 m/s): inside a loose gate, but no robot drives that fast.
        let jumped = Scene::at(&[([2.0, 0.4], 0.2)]);
        let out = m.step(4, 0.4, &jumped.offers(), &floor()).unwrap();
        assert_ne!(out.associations[0], Some(1));
        // Track 1 coasts; the jumped candidate is another object (farther than two robots can
        // stand), so it starts its own track, and neither is reported before one moves.
        let t = m.tracks().iter().find(|t| t.id == 1).unwrap();
        assert!(!t.associated && !t.updated);
        assert_eq!(out.reported_id, None);
        let v = t.estimate.velocity();
        assert!(v.norm() < 0.1, "{v}");
    }

    #[test]
    fn a_lost_track_is_deleted_after_max_coast() {
        let mut m = manager();
        let robot = Scene::at(&[([2.0, 0.0], 0.2)]);
        for k in 0..4 {
            m.step(k, k as f64 * 0.1, &robot.offers(), &floor())
                .unwrap();
        }
        let coast = m.config.max_coast_s;
        let out = m.step(4, 0.3 + coast * 0.5, &[], &floor()).unwrap();
        assert_eq!(out.track.status, TrackStatus::Coasting);
        let out = m.step(5, 0.3 + coast + 0.01, &[], &floor()).unwrap();
        assert_eq!(out.track.status, TrackStatus::None);
        assert!(m.tracks().is_empty());
    }

    #[test]
    fn a_static_look_alike_is_reported_until_the_robot_moves_and_then_never() {
        let mut config = TrackerConfig::default();
        config.manager.unmoved = Unmoved::LowestCost;
        let mut m = manager_with(&config);
        let bin = ([1.5, 1.0], 0.1);
        let mut moved_at = None;
        for k in 0..40usize {
            let t = k as f64 * 0.1;
            // The robot drives at 0.2 m/s along x = 2.5 from y = −1; it scores worse than the bin.
            let robot = ([2.5, -1.0 + 0.2 * t], 0.4);
            let out = m
                .step(k, t, &Scene::at(&[bin, robot]).offers(), &floor())
                .unwrap();
            let Some(e) = out.track.estimate.as_ref() else {
                continue;
            };
            let p = e.position();
            let on_robot = (p.x - 2.5).abs() < 0.15 && (p.y - robot.0[1]).abs() < 0.15;
            if 0.2 * t >= 0.2 + 0.05 {
                moved_at.get_or_insert(k);
                assert!(
                    on_robot,
                    "frame {k}: reported {p} with the robot at {:?}",
                    robot.0
                );
            } else if k >= 2 && 0.2 * t < 0.15 {
                // Before it has moved, the better-scoring static bin is the robot.
                assert!((p - Vector2::new(1.5, 1.0)).norm() < 0.15, "frame {k}: {p}");
            }
        }
        assert!(moved_at.is_some());
    }

    #[test]
    fn beside_a_static_look_alike_nothing_is_reported_until_the_robot_moves() {
        // The default (`unmoved = "alone"`): two unmoved confirmed tracks, one robot to report.
        // Nothing has moved before, so the robot is reported once it starts to move: 0.05 m from
        // where it started and beyond its covariances (0.2 m/s, from frame 0; here the start
        // covariance keeps it until 0.16 m), before it has moved 0.2 m; without the start rule,
        // once it has.
        for (start_moved_m, reported_from) in [(0.05, 3..=9), (0.0, 10..=13)] {
            let mut config = TrackerConfig::default();
            config.manager.start_moved_m = start_moved_m;
            let mut m = manager_with(&config);
            let bin = ([1.5, 1.0], 0.1);
            let mut first = None;
            for k in 0..40usize {
                let t = k as f64 * 0.1;
                let robot = ([2.5, -1.0 + 0.2 * t], 0.4);
                let out = m
                    .step(k, t, &Scene::at(&[bin, robot]).offers(), &floor())
                    .unwrap();
                let Some(e) = out.track.estimate.as_ref() else {
                    assert!(out.reported_id.is_none() && out.reported.is_empty());
                    assert!(first.is_none(), "frame {k}: the robot was reported before");
                    continue;
                };
                first.get_or_insert(k);
                let p = e.position();
                assert!(
                    (p.x - 2.5).abs() < 0.15 && (p.y - robot.0[1]).abs() < 0.15,
                    "frame {k}: {p}"
                );
            }
            let first = first.expect("the robot is reported once it moves");
            assert!(
                reported_from.contains(&first),
                "start_moved_m {start_moved_m}: first reported in frame {first}"
            );
        }
        let bin = ([1.5, 1.0], 0.1);
        // A bin alone is reported: it is the one confirmed track, and nothing says it is not the
        // robot.
        let mut m = manager();
        let lone = Scene::at(&[bin]);
        let out = (0..4)
            .map(|k| m.step(k, k as f64 * 0.1, &lone.offers(), &floor()).unwrap())
            .last()
            .unwrap();
        assert!(out.reported_id.is_some());
    }

    #[test]
    fn the_start_rule_ends_once_a_track_has_moved() {
        // A robot drives 0.6 m and is lost for good; then a bin and a second look-alike appear, and
        // the look-alike creeps off at 0.2 m/s. A static object's view changes only by noise while
        // nothing moves, not once something has (it may hide and uncover others), so the look-alike
        // is reported only once it has moved the full `moved_m`.
        let mut m = manager();
        let mut k = 0usize;
        for _ in 0..30 {
            let t = k as f64 * 0.1;
            let robot = Scene::at(&[([2.5, -1.0 + 0.2 * t], 0.2)]);
            m.step(k, t, &robot.offers(), &floor()).unwrap();
            k += 1;
        }
        assert!(m.tracks()[0].moved);
        while !m.tracks().is_empty() {
            m.step(k, k as f64 * 0.1, &[], &floor()).unwrap();
            k += 1;
        }
        let t0 = k as f64 * 0.1;
        let mut first = None;
        for j in 0..30usize {
            let t = (k + j) as f64 * 0.1;
            let creeping = ([3.0, 1.0 + 0.2 * (t - t0)], 0.2);
            let scene = Scene::at(&[([1.5, -1.0], 0.1), creeping]);
            let out = m.step(k + j, t, &scene.offers(), &floor()).unwrap();
            if out.reported_id.is_some() {
                first.get_or_insert(j);
            }
        }
        let first = first.expect("reported once it has moved 0.2 m");
        assert!(
            (10..=13).contains(&first),
            "first reported {first} frames in"
        );
    }

    #[test]
    fn one_robot_is_reported_however_many_tracks_have_moved() {
        // Two moving objects and a static bin, one robot to report: the moved track with the most
        // associated frames since it moved, and no other.
        let mut m = manager();
        for k in 0..30usize {
            let t = k as f64 * 0.1;
            let scene = Scene::at(&[
                ([1.5, 1.0], 0.1),
                ([2.5, -1.0 + 0.2 * t], 0.4),
                ([3.5, 1.0 - 0.2 * t], 0.3),
            ]);
            let out = m.step(k, t, &scene.offers(), &floor()).unwrap();
            assert!(out.reported.len() <= 1, "frame {k}: {:?}", out.reported);
            if k >= 15 {
                assert!(out.reported_id.is_some(), "frame {k}");
            }
        }
    }

    #[test]
    fn a_look_alike_that_never_moves_keeps_the_report_by_its_cost() {
        // Neither object moves: with `unmoved = "lowest_cost"` the lower mean cost is the robot,
        // whatever the order of the offers; with the default, neither is reported.
        let mut config = TrackerConfig::default();
        config.manager.unmoved = Unmoved::LowestCost;
        for order in [[0, 1], [1, 0]] {
            let objects = [([1.5, 1.0], 0.5), ([2.5, -0.5], 0.2)];
            let scene = Scene::at(&[objects[order[0]], objects[order[1]]]);
            let mut alone = manager();
            for k in 0..10 {
                let out = alone
                    .step(k, k as f64 * 0.1, &scene.offers(), &floor())
                    .unwrap();
                assert!(out.reported_id.is_none(), "frame {k}");
            }
            let mut m = manager_with(&config);
            let mut out = None;
            for k in 0..10 {
                out = Some(
                    m.step(k, k as f64 * 0.1, &scene.offers(), &floor())
                        .unwrap(),
                );
            }
            let p = out.unwrap().track.estimate.unwrap().position();
            assert!((p - Vector2::new(2.5, -0.5)).norm() < 0.15, "{p}");
        }
    }

    #[test]
    fn with_two_robots_both_are_reported_with_ids_that_stay() {
        let mut m = manager().with_max_robots(2);
        let mut ids = Vec::new();
        for k in 0..30usize {
            let t = k as f64 * 0.1;
            // Two robots driving towards each other along y = ±0.3 at 0.2 m/s.
            let scene = Scene::at(&[([1.5 + 0.2 * t, 0.3], 0.2), ([2.5 - 0.2 * t, -0.3], 0.3)]);
            let out = m.step(k, t, &scene.offers(), &floor()).unwrap();
            assert!(out.reported.len() <= 2);
            if k >= 2 {
                assert_eq!(out.reported.len(), 2, "frame {k}");
                let mut here: Vec<(u64, f64)> = out
                    .reported
                    .iter()
                    .map(|r| {
                        (
                            r.track.track_id.unwrap(),
                            r.track.estimate.as_ref().unwrap().x[1],
                        )
                    })
                    .collect();
                here.sort_by_key(|h| h.0);
                // Track 1 follows the robot at y = 0.3, track 2 the one at y = −0.3.
                assert!(
                    (here[0].1 - 0.3).abs() < 0.1 && (here[1].1 + 0.3).abs() < 0.1,
                    "{here:?}"
                );
                ids.push(here.iter().map(|h| h.0).collect::<Vec<_>>());
                assert_eq!(out.reported[0].track.track_id, out.reported_id);
            }
        }
        assert!(ids.iter().all(|i| i == &[1, 2]), "{ids:?}");
    }

    #[test]
    fn a_hidden_robot_keeps_its_track_while_the_other_is_seen_only_with_two_robots() {
        for (max_robots, survives) in [(1, false), (2, true)] {
            let mut m = manager().with_max_robots(max_robots);
            let both = Scene::at(&[([2.0, 0.5], 0.2), ([2.0, -0.5], 0.2)]);
            let one = Scene::at(&[([2.0, 0.5], 0.2)]);
            for k in 0..5 {
                m.step(k, k as f64 * 0.1, &both.offers(), &floor()).unwrap();
            }
            // The second robot is hidden for longer than replace_after_s, shorter than max_coast_s.
            let hidden_s: f64 = 0.5 * (m.config.manager.replace_after_s + m.config.max_coast_s);
            let frames = (hidden_s / 0.1).ceil() as usize;
            for k in 5..5 + frames {
                m.step(k, k as f64 * 0.1, &one.offers(), &floor()).unwrap();
            }
            let alive = m.tracks().iter().any(|t| t.id == 2);
            assert_eq!(alive, survives, "max_robots {max_robots}");
        }
    }

    #[test]
    fn a_candidate_inside_a_gate_is_a_fragment_only_when_no_other_object_fits() {
        for max_robots in [1, 2] {
            let mut m = manager().with_max_robots(max_robots);
            let one = Scene::at(&[([2.0, 0.0], 0.2)]);
            for k in 0..4 {
                m.step(k, k as f64 * 0.1, &one.offers(), &floor()).unwrap();
            }
            // Coasting grows the gate until a point 0.4 m away is inside it: more than two
            // footprint radii (0.342 m) from the track, so another robot, or a look-alike, could
            // stand there.
            for k in 4..12 {
                m.step(k, k as f64 * 0.1, &[], &floor()).unwrap();
            }
            let t = &m.tracks()[0];
            let s =
                t.estimate.pos_cov() + Matrix2::identity() * m.config.manager.centre_std_m.powi(2);
            let e = Vector2::new(0.4, 0.0);
            let d2 = (e.transpose() * s.try_inverse().unwrap() * e)[(0, 0)];
            assert!(
                d2 <= m.config.manager.gate_chi2,
                "{d2}: the test needs it in the gate"
            );
            // Box centres: the body centre 0.4 m (then 0.3 m) beyond the track's, plus the view's
            // offset.
            let sensor = floor().sensor_xy();
            let p = t.estimate.position();
            let o = t.view_offset.at(&sensor, &p);
            let near = Scene::at(&[([p.x + 0.4 + o.x, p.y + o.y], 0.2)]);
            assert!(
                !m.in_a_gate(&near.offers()[0], &sensor),
                "max_robots {max_robots}"
            );
            // Nearer than two robots can stand it is a fragment whatever the robot count.
            let closer = Scene::at(&[([p.x + 0.3 + o.x, p.y + o.y], 0.2)]);
            assert!(
                m.in_a_gate(&closer.offers()[0], &sensor),
                "max_robots {max_robots}"
            );
        }
    }
}
