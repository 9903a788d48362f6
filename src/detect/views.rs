//! The robot as the sensor sees it from where a candidate stands: the features of the cluster the
//! detector would make of the robot at that range, for the detection cost (`target.views`).
//!
//! The paper compares a candidate's box with the box around the whole robot. A sensor sees one side,
//! sampled at its own resolution and blurred by its own noise, and the detector clusters what it sees:
//! a camera at the robot's height sees a tall robot's front only, so the smallest box edge is short
//! and the variance term of the cost (weight 100) alone lifts J above γ3; a LiDAR at 4 m samples the
//! TurtleBot 4's thin standoffs so sparsely that its upper deck forms a cluster of its own and the
//! candidate is the lower body; depth noise at 2.5 m thickens every box along the ray by centimetres.
//! None of that is the robot's box, and all of it follows from the robot description and the sensor.
//!
//! So, once per detector, [`ViewTable::new`] renders the robot alone on a table of ranges (the
//! horizontal distance from the sensor's foot to the robot's centre, [`RANGE_STEP_M`] apart, over the
//! ranges the operation area spans) and [`HEADINGS`] headings, each view as the detector would
//! receive it:
//!
//! 1. **Sampling.** Rays from an eye at the fitted sensor height, on the sensor's angular grid
//!    ([`SensorSampling`]: the Cube 1's 0.21° pulses × its line spacing, the D435i's pixel pitch
//!    1/f), cast at the robot's collision primitives (`src/raycast.rs`; occlusion between the robot's
//!    own parts is exact). Where the sensor's spacing on the robot would be finer than
//!    [`MIN_SPACING_M`] (a camera within ~2 m) the view samples at that spacing and scales DBSCAN's
//!    `min_points` by the ratio of the point densities, so a core point still means the same surface
//!    density — the one approximation here, bounded to thin parts finer than 5 mm.
//! 2. **Noise.** Each hit moves along its ray by N(0, σ(range)), σ the sensor's range noise
//!    ([`super::limits::sensor_sigma_m`], the figures of `docs/sensors.md` and the simulator), drawn
//!    from a fixed seed, so the table is the same on every run.
//! 3. **The detector's own steps.** Points within γ2 of the floor or above the height cap are
//!    dropped; DBSCAN with the configured ε and (scaled) min_points clusters the rest, and clusters
//!    stacked over one footprint are grouped as the detector groups them (`super::stack`); the
//!    largest group — the one holding most of the robot, which the tracker follows — is boxed by
//!    [`fit_box`] and its seven features kept. Views whose largest cluster has fewer than
//!    `target.min_points` points are left out.
//!
//! [`ViewTable::cost`] scores a candidate at horizontal range r against the view of each heading,
//! its features interpolated linearly between the two table ranges around r, and takes the least:
//! the robot at an unknown heading. Against a view, the cost is the paper's J plus the **edge
//! excess** (`edge_excess`): each box edge farther from the view's than the sensor's noise and
//! sampling at r explain ([`edge_tolerance_m`]) adds its excess in tolerances. Without it the paper's
//! weights (0.5 per metre of edge, 100 per m² of variance) take a flat strip whose edge variance
//! happens to equal a view's for the robot; with it, a cluster is robot-like only if its three edges
//! are the robot's as seen from there, and J then ranks the robot-like ones as in the paper. The
//! detector takes the lesser of this and the whole-robot cost (`Detector`'s `cost_of`), since a
//! robot cut by the edge of the field of view or partly hidden is in no view of the whole robot.
//!
//! Each view also keeps its **fill** (`super::silhouette`): how much of its outline rectangle the
//! robot's cluster covers, seen from the eye, a ray that misses the robot counting as see-through.
//! The detector measures the same on a candidate against the frame's returns and adds the
//! fill excess ([`fill_excess`]) against the least fill of the views at its range: a chair leg
//! with a strip of its seat (0.44 × 0.31 × 0.15 m, J 0.6 against a 0.6 m robot) fills 0.47 of its
//! outline where the robot fills at least 0.80.
//!
//! What is left out: the Cube's scan smear of a moving robot (the up and down lines that cover it are
//! ~0.1 s apart: 3 cm at 0.3 m/s, along the motion), the camera's flying pixels and holes, dropouts,
//! and the sensor's pitch (a uniform azimuth/elevation grid about the line of sight stands for the
//! image grid). Each changes a box edge by at most a few centimetres.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::dbscan::Dbscan;
use super::features::{box_features, cost};
use super::limits::{K_SIGMA, sensor_sigma_m};
use super::obb::fit_box;
use super::silhouette::{Fill, Silhouette};
use super::stack::{FloorBox, Stacker};
use crate::config::Sensor;
use crate::raycast::{Primitive, Ray, nearest_hit};
use crate::robot::{RobotModel, Shape};

/// Robot headings relative to the line of sight: 0°, 15°, …, 165° (a robot's box repeats, up to a
/// mirror image it cannot tell apart, after 180°).
pub const HEADINGS: usize = 12;
/// Spacing of the table's ranges, in metres (the box of a view changes by well under a centimetre
/// per 0.25 m of range beyond 1 m).
pub const RANGE_STEP_M: f64 = 0.25;
/// The finest spacing a view samples the robot at, in metres (see the module docs).
pub const MIN_SPACING_M: f64 = 0.005;
/// Seed of the views' noise draws: any fixed value, so the table is the same on every run.
const NOISE_SEED: u64 = 0x05ee_d0f7_ab1e;

/// How a sensor samples its field of view: the angular steps between neighbouring rays.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorSampling {
    /// Between neighbouring rays in azimuth, in radians.
    pub azimuth_step_rad: f64,
    /// Between neighbouring rays in elevation, in radians.
    pub elevation_step_rad: f64,
}

impl SensorSampling {
    /// The sampling of a sensor kind (`docs/sensors.md`):
    /// - Cube 1: pulses 0.21° apart along a line; 295 lines/s at 4.4 Hz are 67 lines per frame over
    ///   the ±14.8° of the eye's centre, interleaved up and down, so 29.6° / 67 = 0.44° apart.
    /// - D435i: one pixel, 1/f with f = 425 px at 848 × 480 (2.35 mrad).
    pub fn of(sensor: Sensor) -> Self {
        match sensor {
            Sensor::Cube1 => Self {
                azimuth_step_rad: 0.21_f64.to_radians(),
                elevation_step_rad: (29.6_f64 / 67.0).to_radians(),
            },
            Sensor::D435i => {
                let step = 1.0 / super::limits::D435I_FOCAL_PX;
                Self {
                    azimuth_step_rad: step,
                    elevation_step_rad: step,
                }
            }
        }
    }
}

/// What a view is rendered with: the sensor, its height above the floor, and the detector's steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewSetup {
    pub sensor: Sensor,
    pub sensor_height_m: f64,
    /// γ2: points at most this far from the floor are dropped.
    pub remove_m: f64,
    /// The height cap (infinite without one).
    pub max_height_m: f64,
    pub eps_m: f64,
    pub min_points: usize,
    /// `target.min_points`: a view whose largest cluster is smaller is left out.
    pub min_candidate_points: usize,
    /// Stacked clusters merge up to this span (`super::stack`, [`super::Limits::stack_span_m`]);
    /// `None` merges none.
    pub stack_span_m: Option<f64>,
}

/// One rendered view: its features and its fill.
type RenderedView = ([f64; 7], Option<f64>);

/// The features of the robot's views on a table of ranges × [`HEADINGS`].
#[derive(Debug, Clone, PartialEq)]
pub struct ViewTable {
    sensor: Sensor,
    /// The first range of the table, in metres.
    first_range_m: f64,
    /// Per range (`first_range_m + i · RANGE_STEP_M`), per heading: the view's features, if any.
    views: Vec<[Option<[f64; 7]>; HEADINGS]>,
    /// Per range, per heading: the view's fill (`super::silhouette`), if any.
    fills: Vec<[Option<f64>; HEADINGS]>,
}

impl ViewTable {
    /// Renders the views of `robot` for ranges from `near_m` to `far_m` (horizontal, sensor foot to
    /// robot centre; widened to whole steps), as the module docs describe.
    pub fn new(robot: &RobotModel, setup: &ViewSetup, near_m: f64, far_m: f64) -> Self {
        Self::with_eps(robot, setup, near_m, far_m, &|_| setup.eps_m)
    }

    /// [`ViewTable::new`] with DBSCAN's eps a function of the view's horizontal range, `eps_m_at`
    /// (`cluster.eps = "range"`: the view clusters with one eps, that of the robot's range, in
    /// place of `setup.eps_m`).
    pub fn with_eps(
        robot: &RobotModel,
        setup: &ViewSetup,
        near_m: f64,
        far_m: f64,
        eps_m_at: &(dyn Fn(f64) -> f64 + Sync),
    ) -> Self {
        let first = (near_m.max(RANGE_STEP_M) / RANGE_STEP_M).floor() * RANGE_STEP_M;
        let count = (((far_m - first) / RANGE_STEP_M).ceil().max(0.0) as usize) + 1;
        // Ranges render in parallel, each from its own seed, so the table does not depend on the
        // thread count.
        let rendered: Vec<[Option<RenderedView>; HEADINGS]> = (0..count)
            .into_par_iter()
            .map(|i| {
                let range_m = first + i as f64 * RANGE_STEP_M;
                let mut rng = ChaCha8Rng::seed_from_u64(NOISE_SEED ^ i as u64);
                let mut renderer = Renderer::new(&ViewSetup {
                    eps_m: eps_m_at(range_m),
                    ..*setup
                });
                std::array::from_fn(|k| {
                    let yaw = std::f64::consts::PI * k as f64 / HEADINGS as f64;
                    renderer.features(robot, yaw, range_m, &mut rng)
                })
            })
            .collect();
        Self {
            sensor: setup.sensor,
            first_range_m: first,
            views: rendered.iter().map(|r| r.map(|v| v.map(|v| v.0))).collect(),
            fills: rendered
                .iter()
                .map(|r| r.map(|v| v.and_then(|v| v.1)))
                .collect(),
        }
    }

    /// The ranges the table covers, in metres.
    pub fn range_span_m(&self) -> (f64, f64) {
        let last = self.first_range_m + (self.views.len().max(1) - 1) as f64 * RANGE_STEP_M;
        (self.first_range_m, last)
    }

    /// The views' features at table range index `i` (one entry per heading, `None` where the view
    /// was left out).
    pub fn at(&self, i: usize) -> Option<&[Option<[f64; 7]>; HEADINGS]> {
        self.views.get(i)
    }

    /// The views' fills at table range index `i` (`super::silhouette`; `None` where the view was
    /// left out or not measured).
    pub fn fills_at(&self, i: usize) -> Option<&[Option<f64>; HEADINGS]> {
        self.fills.get(i)
    }

    /// The least fill over the headings' views at horizontal range `range_m`, the lesser of the
    /// two table ranges around it; `None` outside the table or where no view has one.
    pub fn min_fill(&self, range_m: f64) -> Option<f64> {
        let x = (range_m - self.first_range_m) / RANGE_STEP_M;
        if x.is_nan() || x < 0.0 || x > (self.fills.len().max(1) - 1) as f64 {
            return None;
        }
        let i = x.floor() as usize;
        let rows = [self.fills.get(i), self.fills.get(i + 1)];
        rows.iter()
            .flatten()
            .flat_map(|row| row.iter().flatten())
            .copied()
            .reduce(f64::min)
    }

    /// The least cost of `features` over the headings' views at horizontal range `range_m`
    /// (features interpolated between the two table ranges around it), each the paper's J against
    /// the view plus its edge excess (`edge_excess`); `None` outside the table or where no heading
    /// has a view at both ranges.
    pub fn cost(&self, features: &[f64; 7], range_m: f64, weights: &[f64; 7]) -> Option<f64> {
        let x = (range_m - self.first_range_m) / RANGE_STEP_M;
        if x.is_nan() || x < 0.0 || x > (self.views.len() - 1) as f64 {
            return None;
        }
        let i = (x.floor() as usize).min(self.views.len().saturating_sub(2));
        let t = x - i as f64;
        let far = self.views.get(i + 1).unwrap_or(&self.views[i]);
        let views: [Option<[f64; 7]>; HEADINGS] = std::array::from_fn(|k| {
            let (a, b) = (self.views[i][k].as_ref()?, far[k].as_ref()?);
            Some(std::array::from_fn(|j| a[j] + t * (b[j] - a[j])))
        });
        let tol_m = edge_tolerance_m(self.sensor, range_m);
        (0..HEADINGS)
            .filter_map(|k| {
                let view = views[k].as_ref()?;
                let neighbours = [
                    views[(k + HEADINGS - 1) % HEADINGS]
                        .as_ref()
                        .unwrap_or(view),
                    views[(k + 1) % HEADINGS].as_ref().unwrap_or(view),
                ];
                Some(cost(features, view, weights) + edge_excess(features, view, neighbours, tol_m))
            })
            .reduce(f64::min)
    }
}

/// How far a box edge of the robot's cluster may lie from the view's, in metres, from the sensor's
/// noise and sampling at horizontal range `range_m`: k·σ (the extreme noise draws that set a box's
/// extent differ from the view's by a fraction of σ; k = [`K_SIGMA`] covers them with margin) plus two
/// ray spacings (a box end can fall anywhere between two rays, at either end).
pub fn edge_tolerance_m(sensor: Sensor, range_m: f64) -> f64 {
    let s = SensorSampling::of(sensor);
    let spacing = s.azimuth_step_rad.max(s.elevation_step_rad) * range_m;
    K_SIGMA * sensor_sigma_m(sensor, range_m) + 2.0 * spacing
}

/// The fill excess of a candidate whose outline fills `fill` against the least fill of the robot's
/// views at its range, `view_fill`: in units of the fill's phase tolerance
/// ([`Fill::phase_tolerance`]) beyond the first, `max(0, (view_fill − fill_ratio) / tol − 1)` —
/// zero for the robot within the grid's phase, and about 1 per tolerance of holes a robot would not
/// show (a chair leg with a strip of its seat against a solid 0.6 m robot: 0.47 against 0.80,
/// tolerance 0.17, excess 1.0). It is added to J, as the edge excess is.
pub fn fill_excess(fill: &Fill, view_fill: f64) -> f64 {
    let Some(ratio) = fill.ratio() else {
        return 0.0;
    };
    ((view_fill - ratio) / fill.phase_tolerance() - 1.0).max(0.0)
}

/// The cell of the fill's grid (`super::silhouette`) at horizontal range `range_m`, in radians: two
/// ray spacings of the sensor, or of the views' coarsest sampling ([`MIN_SPACING_M`]) where that is
/// coarser, so that a solid surface puts a return into every cell in the frame and in the views.
pub fn fill_cell_rad(sensor: Sensor, range_m: f64) -> f64 {
    let s = SensorSampling::of(sensor);
    2.0 * s
        .azimuth_step_rad
        .max(s.elevation_step_rad)
        .max(MIN_SPACING_M / range_m.max(1e-3))
}

/// The edges' excess over the view: for each box edge l_i of the candidate, how many tolerances
/// beyond the first it lies outside the span of the view's edge and the midpoints towards the two
/// neighbouring headings' (the robot's true heading lies between table headings), summed:
/// Σ_i max(0, dist(l_i, span_i) / tol − 1). Zero for the robot within its noise and sampling; a flat
/// strip the paper's weights would take for a robot (0.37 × 0.08 × 0.03 m against a 0.58 × 0.33 ×
/// 0.22 m view: J 0.9, the variances alike) pays ~4 for its second edge alone.
fn edge_excess(
    features: &[f64; 7],
    view: &[f64; 7],
    neighbours: [&[f64; 7]; 2],
    tol_m: f64,
) -> f64 {
    (0..3)
        .map(|i| {
            let mids = neighbours.map(|n| (n[i] + view[i]) / 2.0);
            let lo = view[i].min(mids[0]).min(mids[1]);
            let hi = view[i].max(mids[0]).max(mids[1]);
            let dist = (lo - features[i]).max(features[i] - hi).max(0.0);
            (dist / tol_m - 1.0).max(0.0)
        })
        .sum()
}

/// The buffers and settings one view is rendered with.
struct Renderer {
    setup: ViewSetup,
    sampling: SensorSampling,
    primitives: Vec<Primitive>,
    points: Vec<[f32; 3]>,
    largest: Vec<[f32; 3]>,
    /// The clusters' boxes and their grouping (`super::stack`).
    boxes: Vec<FloorBox>,
    stacker: Stacker,
    /// Far points along the rays that missed the robot, relative to the eye.
    misses: Vec<[f32; 3]>,
    silhouette: Silhouette,
}

impl Renderer {
    fn new(setup: &ViewSetup) -> Self {
        Self {
            setup: *setup,
            sampling: SensorSampling::of(setup.sensor),
            primitives: Vec::new(),
            points: Vec::new(),
            largest: Vec::new(),
            boxes: Vec::new(),
            stacker: Stacker::default(),
            misses: Vec::new(),
            silhouette: Silhouette::default(),
        }
    }

    /// The features and the fill of the largest cluster of the robot at heading `yaw` and horizontal
    /// range `range_m` (steps 1–3 of the module docs), `None` when it is too small.
    fn features(
        &mut self,
        robot: &RobotModel,
        yaw: f64,
        range_m: f64,
        rng: &mut ChaCha8Rng,
    ) -> Option<([f64; 7], Option<f64>)> {
        let density = self.sample(robot, yaw, range_m, rng);
        let min_points = ((self.setup.min_points as f64 * density).round() as usize).max(2);
        let mut dbscan = Dbscan::new(self.setup.eps_m, min_points).ok()?;
        let clusters = dbscan.cluster(&self.points).ok()?;
        // The detector's candidates: stacked clusters grouped (the view's frame has z up).
        let points = &self.points;
        self.boxes.clear();
        self.boxes.extend((0..clusters).map(|k| {
            let mut b = FloorBox::EMPTY;
            if self.setup.stack_span_m.is_some() {
                for &i in dbscan.members(k) {
                    b.add(points[i as usize].map(f64::from));
                }
            }
            b
        }));
        self.stacker.group(
            &self.boxes,
            self.setup.stack_span_m.unwrap_or(f64::NEG_INFINITY),
            self.setup.eps_m,
        );
        let size = |g: &[usize]| g.iter().map(|&k| dbscan.members(k).len()).sum::<usize>();
        let largest = self.stacker.groups().max_by_key(|g| size(g))?;
        self.largest.clear();
        for &k in largest {
            self.largest
                .extend(dbscan.members(k).iter().map(|&i| points[i as usize]));
        }
        let min_candidate = (self.setup.min_candidate_points as f64 * density).round() as usize;
        if self.largest.len() < min_candidate.max(10) {
            return None;
        }
        let features = fit_box(&self.largest).map(|obb| box_features(obb.edges_m))?;
        // The fill, seen from the eye: the rays that missed the robot passed through.
        let eye = [0.0, 0.0, self.setup.sensor_height_m].map(|v: f64| v as f32);
        let eye = [-(range_m as f32), eye[1], eye[2]];
        for p in &mut self.largest {
            *p = [p[0] - eye[0], p[1] - eye[1], p[2] - eye[2]];
        }
        let fill = self
            .silhouette
            .fill(
                &self.largest,
                &self.misses,
                &Vector3::z(),
                fill_cell_rad(self.setup.sensor, range_m),
                edge_tolerance_m(self.setup.sensor, range_m),
            )
            .and_then(|f| f.ratio());
        Some((features, fill))
    }

    /// Fills `points` with the noisy, ground-removed and capped hits of the robot at `yaw` seen from
    /// `range_m`, in a frame with the robot's base at the origin; returns the ratio of the view's
    /// point density to the sensor's (1 unless the view samples coarser, see [`MIN_SPACING_M`]).
    fn sample(&mut self, robot: &RobotModel, yaw: f64, range_m: f64, rng: &mut ChaCha8Rng) -> f64 {
        let floor_from_base = Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        );
        self.primitives.clear();
        self.primitives.extend(robot.collisions.iter().map(|c| {
            let pose = floor_from_base * c.pose;
            match c.shape {
                Shape::Box { size_m } => Primitive::oriented_box(&pose, size_m),
                Shape::Cylinder { radius_m, length_m } => {
                    Primitive::cylinder(&pose, radius_m, length_m)
                }
                Shape::Sphere { radius_m } => Primitive::sphere(&pose, radius_m),
            }
        }));
        let eye = Vector3::new(-range_m, 0.0, self.setup.sensor_height_m);
        let (az_lo, az_hi, el_lo, el_hi) = angular_bounds(robot, &floor_from_base, &eye);
        let coarsest = MIN_SPACING_M / range_m;
        let az_step = self.sampling.azimuth_step_rad.max(coarsest);
        let el_step = self.sampling.elevation_step_rad.max(coarsest);
        let density = (self.sampling.azimuth_step_rad / az_step)
            * (self.sampling.elevation_step_rad / el_step);
        self.points.clear();
        self.misses.clear();
        let sigma = sensor_sigma_m(self.setup.sensor, range_m);
        let (n_az, n_el) = (
            ((az_hi - az_lo) / az_step).ceil() as i64,
            ((el_hi - el_lo) / el_step).ceil() as i64,
        );
        for j in 0..=n_el {
            let el = el_lo + j as f64 * el_step;
            for i in 0..=n_az {
                let az = az_lo + i as f64 * az_step;
                let dir = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
                let ray = Ray { origin: eye, dir };
                let Some((t, _)) = nearest_hit(&ray, &self.primitives) else {
                    let far = dir * (4.0 * range_m + 10.0);
                    self.misses.push([far.x as f32, far.y as f32, far.z as f32]);
                    continue;
                };
                let noise = standard_normal(rng);
                let p = ray.at(t + sigma * noise);
                if p.z > self.setup.remove_m && p.z <= self.setup.max_height_m {
                    self.points.push([p.x as f32, p.y as f32, p.z as f32]);
                }
            }
        }
        density
    }
}

/// One N(0, 1) draw (Box–Muller).
fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    let u: f64 = 1.0 - rng.random::<f64>();
    let v: f64 = rng.random();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// The azimuth and elevation span (radians, about +x from `eye`) of the robot's bounding box posed
/// by `floor_from_base`: the corners' directions, so every ray that can hit the robot lies inside.
fn angular_bounds(
    robot: &RobotModel,
    floor_from_base: &Isometry3<f64>,
    eye: &Vector3<f64>,
) -> (f64, f64, f64, f64) {
    let (lo, hi) = robot.bounds();
    let mut b = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for k in 0..8 {
        let corner = Vector3::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        );
        let d = floor_from_base.transform_point(&corner.into()).coords - eye;
        let az = d.y.atan2(d.x);
        let el = d.z.atan2(d.x.hypot(d.y));
        b = (b.0.min(az), b.1.max(az), b.2.min(el), b.3.max(el));
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup(sensor: Sensor, height_m: f64) -> ViewSetup {
        ViewSetup {
            sensor,
            sensor_height_m: height_m,
            remove_m: 0.02,
            max_height_m: 0.42,
            eps_m: 0.03,
            min_points: 30,
            min_candidate_points: 50,
            stack_span_m: None,
        }
    }

    #[test]
    fn a_camera_below_a_tall_robots_top_sees_its_front_only() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("assets")
            .join("turtlebot4_payload.urdf");
        let robot = RobotModel::from_urdf_file(&path).unwrap();
        let s = ViewSetup {
            max_height_m: 0.7,
            ..setup(Sensor::D435i, 0.5)
        };
        // At 1 m the depth noise (σ 3.8 mm) widens a box by a few centimetres only.
        let table = ViewTable::new(&robot, &s, 1.0, 1.25);
        assert_eq!(table.range_span_m(), (1.0, 1.25));
        let edges = robot.box_edges();
        let views: Vec<_> = (0..2)
            .flat_map(|i| table.at(i).unwrap())
            .flatten()
            .collect();
        assert_eq!(views.len(), 2 * HEADINGS);
        // The far side is hidden: every box is shallower than the whole robot's (its axes follow
        // the visible points, as a cluster's do, so l1 may run diagonally), some by far.
        for f in &views {
            assert!(f[2] < edges[2] && f.iter().all(|v| v.is_finite()), "{f:?}");
        }
        assert!(views.iter().any(|f| f[2] < 0.85 * edges[2]), "{views:?}");
    }

    #[test]
    fn a_view_costs_nothing_against_itself_and_the_table_is_reproducible() {
        let robot = RobotModel::turtlebot4();
        let s = setup(Sensor::D435i, 0.5);
        let table = ViewTable::new(&robot, &s, 1.0, 2.0);
        assert_eq!(table, ViewTable::new(&robot, &s, 1.0, 2.0));
        let w = [0.5, 0.5, 0.5, 100.0, 2.0, 1.0, 1.0];
        let f = table.at(2).unwrap()[3].unwrap();
        assert!(table.cost(&f, 1.5, &w).unwrap().abs() < 1e-12);
        // Outside the table there is no view to compare with.
        assert_eq!(table.cost(&f, 0.9, &w), None);
        assert_eq!(table.cost(&f, 2.01, &w), None);
    }

    #[test]
    fn a_box_robot_is_solid_and_the_turtlebots_standoffs_are_not() {
        let tall = RobotModel::from_urdf_file(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("assets/turtlebot4_payload.urdf"),
        )
        .unwrap();
        let s = ViewSetup {
            eps_m: 0.06,
            min_points: 8,
            min_candidate_points: 10,
            max_height_m: 0.65,
            remove_m: 0.05,
            ..setup(Sensor::Cube1, 1.0)
        };
        let min_fill = |robot: &RobotModel| ViewTable::new(robot, &s, 2.0, 2.0).min_fill(2.0);
        // The payload box above the body fills its outline; the TurtleBot 4's plate on four
        // 12 mm standoffs leaves most of the space between plate and shell open.
        let (solid, open) = (
            min_fill(&tall).unwrap(),
            min_fill(&RobotModel::turtlebot4()).unwrap(),
        );
        assert!(solid > 0.75 && open < solid - 0.05, "{solid} {open}");
        // Outside the table there is no fill to compare with.
        assert_eq!(ViewTable::new(&tall, &s, 2.0, 2.0).min_fill(2.5), None);
    }

    #[test]
    fn the_fill_excess_counts_tolerances_beyond_the_first() {
        let f = |occupied, see_through| Fill {
            occupied,
            see_through,
            size: [10, 10],
        };
        // 10 × 10 cells: a phase tolerance of 0.2.
        assert!((f(80, 20).phase_tolerance() - 0.2).abs() < 1e-12);
        assert_eq!(fill_excess(&f(80, 20), 0.8), 0.0);
        assert_eq!(fill_excess(&f(70, 30), 0.8), 0.0);
        assert!((fill_excess(&f(40, 60), 0.8) - 1.0).abs() < 1e-12);
        // A cluster no ray saw through, or one with nothing in it, pays nothing.
        assert_eq!(fill_excess(&f(0, 0), 0.8), 0.0);
    }

    #[test]
    fn a_robot_above_the_cap_or_out_of_sight_has_no_view() {
        let robot = RobotModel::turtlebot4();
        let s = ViewSetup {
            max_height_m: 0.01,
            ..setup(Sensor::D435i, 0.5)
        };
        let table = ViewTable::new(&robot, &s, 1.5, 1.5);
        assert!(table.at(0).unwrap().iter().all(Option::is_none));
        assert_eq!(table.cost(&[0.0; 7], 1.5, &[1.0; 7]), None);
    }

    #[test]
    fn the_cube_at_range_sees_the_turtlebots_lower_body_as_its_own_cluster() {
        // The standoffs (12 mm across) between the TurtleBot 4's body and its top plate get one
        // pulse column at best beyond a few metres, so the plate separates and the robot's
        // largest cluster is the body: lower than the whole robot.
        let robot = RobotModel::turtlebot4();
        let s = ViewSetup {
            eps_m: 0.06,
            min_points: 8,
            min_candidate_points: 10,
            max_height_m: 0.39,
            remove_m: 0.05,
            ..setup(Sensor::Cube1, 1.6)
        };
        let table = ViewTable::new(&robot, &s, 2.0, 4.5);
        let near = table.at(0).unwrap().iter().flatten().next().unwrap();
        let far = table.at(10).unwrap().iter().flatten().next().unwrap();
        assert!(far[2] < near[2] - 0.05, "near {near:?} far {far:?}");
    }
}
