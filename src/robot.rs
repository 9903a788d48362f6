//! The robot description: collision primitives from a URDF, the detection prior they give, and the
//! footprint used for ground truth.
//!
//! The union of the collision primitives (boxes, cylinders, spheres, with their origins and the fixed
//! joints between links) is the robot's shape, in its base frame: x forward, z up, floor at z = 0, body
//! centre at the origin. Meshes are listed in [`RobotModel::meshes`], never silently dropped. The shipped
//! TurtleBot 4 model (`assets/turtlebot4.urdf`) is mesh-free.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

mod outline;
pub use outline::{HARMONICS, OutlineDeviation, harmonic_variances};

/// The shipped TurtleBot 4 URDF text.
pub const TURTLEBOT4_URDF: &str = include_str!("../assets/turtlebot4.urdf");

/// A collision primitive's geometry, in its own frame (URDF conventions: boxes centred, cylinders along
/// local z and centred).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// Edge lengths along local x, y, z.
    Box {
        size_m: Vector3<f64>,
    },
    /// Radius and length along local z.
    Cylinder {
        radius_m: f64,
        length_m: f64,
    },
    Sphere {
        radius_m: f64,
    },
}

/// One collision primitive placed in the robot's base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Collision {
    /// The URDF collision name, or `link[index]`.
    pub name: String,
    pub shape: Shape,
    /// `base_from_primitive`.
    pub pose: Isometry3<f64>,
}

/// A robot's shape: the union of its collision primitives.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotModel {
    pub name: String,
    pub collisions: Vec<Collision>,
    /// Mesh collisions that were not turned into primitives (`link: filename`).
    pub meshes: Vec<String>,
    /// The robot as built, when it differs from its description: this deviation is added to the
    /// radius of its outline parts ([`RobotModel::outline_parts`]). `None`: the description itself.
    pub outline_deviation: Option<OutlineDeviation>,
}

/// A URDF that cannot be used, naming the file and the element.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    #[error("reading URDF {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("URDF {path}: {message}")]
    Invalid { path: PathBuf, message: String },
}

impl RobotModel {
    /// The shipped TurtleBot 4 model.
    pub fn turtlebot4() -> Self {
        Self::from_urdf_str(TURTLEBOT4_URDF, Path::new("assets/turtlebot4.urdf"))
            .expect("the shipped TurtleBot 4 URDF is valid")
    }

    /// Reads a URDF file.
    pub fn from_urdf_file(path: &Path) -> Result<Self, RobotError> {
        let text = std::fs::read_to_string(path).map_err(|source| RobotError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_urdf_str(&text, path)
    }

    /// Parses URDF text; `path` names it in errors.
    pub fn from_urdf_str(text: &str, path: &Path) -> Result<Self, RobotError> {
        let err = |message: String| invalid(path, message);
        let doc = roxmltree::Document::parse(text).map_err(|e| err(format!("not XML: {e}")))?;
        let robot = doc.root_element();
        if robot.tag_name().name() != "robot" {
            return Err(err(format!(
                "root element is <{}>, expected <robot>",
                robot.tag_name().name()
            )));
        }
        let name = robot.attribute("name").unwrap_or("robot").to_string();
        let parent_of = joint_tree(robot, path)?;
        let mut collisions = Vec::new();
        let mut meshes = Vec::new();
        for link in robot.children().filter(|n| n.has_tag_name("link")) {
            link_collisions(link, &parent_of, path, &mut collisions, &mut meshes)?;
        }
        if collisions.is_empty() {
            return Err(err(format!(
                "no box, cylinder or sphere collision{}",
                if meshes.is_empty() {
                    String::new()
                } else {
                    format!(" (only meshes: {})", meshes.join(", "))
                }
            )));
        }
        Ok(Self {
            name,
            collisions,
            meshes,
            outline_deviation: None,
        })
    }

    /// Which collisions make the outline an as-built deviation changes: the upright cylinders
    /// centred on the body axis with the largest radius among those (the TurtleBot 4's bumper body).
    pub fn outline_parts(&self) -> Vec<bool> {
        let upright = |c: &Collision| {
            let axis = c.pose.rotation * Vector3::z();
            let o = c.pose.translation.vector;
            matches!(c.shape, Shape::Cylinder { .. })
                && axis.z.abs() > 1.0 - 1e-9
                && o.x.hypot(o.y) < 1e-9
        };
        let radius = |c: &Collision| match c.shape {
            Shape::Cylinder { radius_m, .. } => radius_m,
            _ => 0.0,
        };
        let largest = self
            .collisions
            .iter()
            .filter(|c| upright(c))
            .map(radius)
            .fold(0.0, f64::max);
        self.collisions
            .iter()
            .map(|c| upright(c) && radius(c) >= largest - 1e-12 && largest > 0.0)
            .collect()
    }

    /// This robot as built: its outline parts' radius deviates by `deviation` (a draw of the
    /// robot's tolerances, `sim::AsBuilt`). `None` when the robot has no outline part (no upright
    /// cylinder on its body axis), or when the deviation would make a radius non-positive.
    pub fn as_built(&self, deviation: OutlineDeviation) -> Option<Self> {
        let parts = self.outline_parts();
        let smallest = self
            .collisions
            .iter()
            .zip(&parts)
            .filter_map(|(c, &p)| match c.shape {
                Shape::Cylinder { radius_m, .. } if p => Some(radius_m),
                _ => None,
            })
            .fold(f64::INFINITY, f64::min);
        if !smallest.is_finite() || deviation.bound_m() >= smallest {
            return None;
        }
        Some(Self {
            outline_deviation: Some(deviation),
            ..self.clone()
        })
    }

    /// The axis-aligned bounds `(min, max)` of the union of primitives, in the base frame.
    pub fn bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for c in &self.collisions {
            let (clo, chi) = primitive_bounds(c);
            lo = lo.inf(&clo);
            hi = hi.sup(&chi);
        }
        // An as-built outline reaches at most its deviation's bound beyond the description.
        if let Some(d) = &self.outline_deviation {
            let grow = Vector3::new(d.bound_m(), d.bound_m(), 0.0);
            lo -= grow;
            hi += grow;
        }
        (lo, hi)
    }

    /// The box edges of the union, sorted l1 ≥ l2 ≥ l3.
    pub fn box_edges(&self) -> [f64; 3] {
        let (lo, hi) = self.bounds();
        let mut e = [hi.x - lo.x, hi.y - lo.y, hi.z - lo.z];
        e.sort_by(|a, b| b.total_cmp(a));
        e
    }

    /// The footprint: the convex hull of the primitives projected onto the floor, counter-clockwise,
    /// in the base frame. Circles are sampled with `segments` vertices.
    pub fn footprint(&self, segments: usize) -> Vec<[f64; 2]> {
        self.footprint_of(segments, |_| true)
    }

    /// The footprint of the primitives whose index `keep` selects.
    fn footprint_of(&self, segments: usize, keep: impl Fn(usize) -> bool) -> Vec<[f64; 2]> {
        let segments = segments.max(8);
        let mut pts: Vec<[f64; 2]> = Vec::new();
        let outline = self.outline_parts();
        let kept = self.collisions.iter().enumerate().filter(|(i, _)| keep(*i));
        for (i, c) in kept {
            let deviation = self.outline_deviation.filter(|_| outline[i]);
            match c.shape {
                Shape::Box { size_m } => {
                    for corner in box_corners(&size_m) {
                        let p = c.pose * Point3::from(corner);
                        pts.push([p.x, p.y]);
                    }
                }
                Shape::Cylinder { radius_m, length_m } => {
                    for end in [-0.5, 0.5] {
                        for k in 0..segments {
                            let a = std::f64::consts::TAU * k as f64 / segments as f64;
                            let r = radius_m + deviation.map_or(0.0, |d| d.at(a));
                            let p = c.pose * Point3::new(r * a.cos(), r * a.sin(), end * length_m);
                            pts.push([p.x, p.y]);
                        }
                    }
                }
                Shape::Sphere { radius_m } => {
                    let o = c.pose.translation.vector;
                    for k in 0..segments {
                        let a = std::f64::consts::TAU * k as f64 / segments as f64;
                        pts.push([o.x + radius_m * a.cos(), o.y + radius_m * a.sin()]);
                    }
                }
            }
        }
        convex_hull(pts)
    }

    /// The robot's outermost height band `(low, high)` above the floor, in metres: the longest run
    /// of heights at which the primitives reaching that height have the whole footprint as their
    /// hull (area within 2 %). Sensors see the robot's outline there: the TurtleBot 4's bumper body,
    /// 0.005–0.095 m, not its narrower shell above. A primitive reaches a height when its
    /// axis-aligned bounds span it (exact for upright primitives, generous for tilted ones); the set
    /// changes only at the primitives' lower and upper bounds, so each interval between consecutive
    /// bounds is tested once, at its middle. `None` when no height qualifies.
    pub fn outer_band_m(&self) -> Option<(f64, f64)> {
        let full = polygon_area(&self.footprint(64));
        let bounds: Vec<(f64, f64)> = self
            .collisions
            .iter()
            .map(|c| {
                let (a, b) = primitive_bounds(c);
                (a.z, b.z)
            })
            .collect();
        let mut cuts: Vec<f64> = bounds
            .iter()
            .flat_map(|&(a, b)| [a, b])
            .filter(|z| z.is_finite())
            .collect();
        if full.is_nan() || full <= 0.0 || cuts.is_empty() {
            return None;
        }
        cuts.sort_by(f64::total_cmp);
        cuts.dedup();
        let mut best: Option<(f64, f64)> = None;
        let mut run: Option<(f64, f64)> = None;
        for w in cuts.windows(2) {
            let (a, b) = (w[0], w[1]);
            let z = 0.5 * (a + b);
            let hull = self.footprint_of(64, |i| bounds[i].0 <= z && z <= bounds[i].1);
            if polygon_area(&hull) >= 0.98 * full {
                run = Some(run.map_or((a, b), |(start, _)| (start, b)));
            } else {
                run = None;
            }
            if let Some((start, end)) = run
                && best.is_none_or(|(x, y)| end - start > y - x)
            {
                best = Some((start, end));
            }
        }
        best.map(|(a, b)| (a.max(0.0), b))
    }

    /// The largest distance of the footprint from the body centre.
    pub fn footprint_radius_m(&self) -> f64 {
        self.footprint(64)
            .iter()
            .map(|p| p[0].hypot(p[1]))
            .fold(0.0, f64::max)
    }

    /// The footprint's mean radius: its distance from the body centre along a ray, averaged over
    /// 360 directions, in metres (a circle's radius; a 0.60 × 0.40 m rectangle's 0.272 m). 0 when
    /// the centre lies outside the footprint.
    pub fn footprint_mean_radius_m(&self) -> f64 {
        const DIRECTIONS: usize = 360;
        let hull = self.footprint(64);
        let n = hull.len();
        if n < 3 || self.footprint_inner_radius_m() <= 0.0 {
            return 0.0;
        }
        let sum: f64 = (0..DIRECTIONS)
            .map(|k| {
                let (dy, dx) = (std::f64::consts::TAU * k as f64 / DIRECTIONS as f64).sin_cos();
                // The ray leaves a convex polygon holding the origin through one edge: the least
                // positive crossing.
                (0..n)
                    .filter_map(|i| {
                        let (a, b) = (hull[i], hull[(i + 1) % n]);
                        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                        let denom = dx * ey - dy * ex;
                        if denom.abs() < 1e-15 {
                            return None;
                        }
                        let t = (a[0] * ey - a[1] * ex) / denom;
                        let s = (a[0] * dy - a[1] * dx) / denom;
                        (t > 0.0 && (-1e-12..=1.0 + 1e-12).contains(&s)).then_some(t)
                    })
                    .fold(f64::INFINITY, f64::min)
            })
            .filter(|t| t.is_finite())
            .sum();
        sum / DIRECTIONS as f64
    }

    /// The footprint's diameter: the greatest distance between two of its points, in metres. The
    /// footprint's extent along any direction, at any heading, is at most this.
    pub fn footprint_diameter_m(&self) -> f64 {
        let hull = self.footprint(64);
        hull.iter()
            .flat_map(|a| hull.iter().map(move |b| (a[0] - b[0]).hypot(a[1] - b[1])))
            .fold(0.0, f64::max)
    }

    /// The robot's height: the top of its highest primitive above the floor (z = 0), in metres.
    pub fn height_m(&self) -> f64 {
        self.bounds().1.z
    }

    /// The radius of the largest circle about the body centre inside the footprint (the distance from
    /// the centre to the nearest footprint edge; 0 when the centre lies outside it): anything nearer
    /// than this to the centre, horizontally, is inside the robot.
    pub fn footprint_inner_radius_m(&self) -> f64 {
        let hull = self.footprint(64);
        let n = hull.len();
        if n < 3 {
            return 0.0;
        }
        (0..n)
            .map(|i| {
                let (a, b) = (hull[i], hull[(i + 1) % n]);
                let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                // Signed distance of the origin to the left of edge a → b (the hull is
                // counter-clockwise, so the inside is on the left).
                (ex * (-a[1]) - ey * (-a[0])) / ex.hypot(ey).max(f64::MIN_POSITIVE)
            })
            .fold(f64::INFINITY, f64::min)
            .max(0.0)
    }

    /// The footprint's smallest width: the least distance between two parallel lines enclosing it
    /// (a circle's diameter), in metres. From any side, a sensor sees the robot at least this wide.
    pub fn footprint_min_width_m(&self) -> f64 {
        let hull = self.footprint(64);
        let n = hull.len();
        if n < 3 {
            return 0.0;
        }
        // The smallest width is attained with one line along a hull edge (rotating calipers).
        (0..n)
            .map(|i| {
                let (a, b) = (hull[i], hull[(i + 1) % n]);
                let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                let len = ex.hypot(ey).max(f64::MIN_POSITIVE);
                hull.iter()
                    .map(|p| (ex * (p[1] - a[1]) - ey * (p[0] - a[0])).abs() / len)
                    .fold(0.0, f64::max)
            })
            .fold(f64::INFINITY, f64::min)
    }
}

fn box_corners(size: &Vector3<f64>) -> [Vector3<f64>; 8] {
    let h = size / 2.0;
    let mut out = [Vector3::zeros(); 8];
    for (i, c) in out.iter_mut().enumerate() {
        *c = Vector3::new(
            if i & 1 == 0 { -h.x } else { h.x },
            if i & 2 == 0 { -h.y } else { h.y },
            if i & 4 == 0 { -h.z } else { h.z },
        );
    }
    out
}

fn primitive_bounds(c: &Collision) -> (Vector3<f64>, Vector3<f64>) {
    let centre = c.pose.translation.vector;
    let r = c.pose.rotation.to_rotation_matrix();
    let half = match c.shape {
        Shape::Box { size_m } => {
            let h = size_m / 2.0;
            r.matrix().abs() * h
        }
        Shape::Cylinder { radius_m, length_m } => {
            // Extent along world axis i: |R_i2| L/2 + r sqrt(1 − R_i2²).
            let axis = r.matrix().column(2);
            Vector3::from_fn(|i, _| {
                let a = axis[i].abs().min(1.0);
                a * length_m / 2.0 + radius_m * (1.0 - a * a).sqrt()
            })
        }
        Shape::Sphere { radius_m } => Vector3::repeat(radius_m),
    };
    (centre - half, centre + half)
}

/// A [`RobotError::Invalid`] naming `path`.
fn invalid(path: &Path, message: String) -> RobotError {
    RobotError::Invalid {
        path: path.to_path_buf(),
        message,
    }
}

/// Each child link's parent link and `parent_from_child` pose, from the `<joint>` elements.
fn joint_tree(
    robot: roxmltree::Node,
    path: &Path,
) -> Result<HashMap<String, (String, Isometry3<f64>)>, RobotError> {
    let mut parent_of = HashMap::new();
    for joint in robot.children().filter(|n| n.has_tag_name("joint")) {
        let jname = joint.attribute("name").unwrap_or("?");
        let link_attr = |tag: &str| {
            joint
                .children()
                .find(|n| n.has_tag_name(tag))
                .and_then(|n| n.attribute("link"))
                .map(str::to_string)
                .ok_or_else(|| invalid(path, format!("joint `{jname}` has no <{tag} link=...>")))
        };
        let parent = link_attr("parent")?;
        let child = link_attr("child")?;
        let origin = parse_origin(joint, path)?;
        if parent_of.insert(child.clone(), (parent, origin)).is_some() {
            let message = format!("link `{child}` is the child of two joints");
            return Err(invalid(path, message));
        }
    }
    Ok(parent_of)
}

/// Appends one `<link>`'s collision primitives, posed in the base frame, to `collisions` and its mesh
/// collisions to `meshes`.
fn link_collisions(
    link: roxmltree::Node,
    parent_of: &HashMap<String, (String, Isometry3<f64>)>,
    path: &Path,
    collisions: &mut Vec<Collision>,
    meshes: &mut Vec<String>,
) -> Result<(), RobotError> {
    let lname = link.attribute("name").unwrap_or("?").to_string();
    let base_from_link = link_pose(&lname, parent_of, path)?;
    for (index, col) in link
        .children()
        .filter(|n| n.has_tag_name("collision"))
        .enumerate()
    {
        let cname = col
            .attribute("name")
            .map(str::to_string)
            .unwrap_or_else(|| format!("{lname}[{index}]"));
        let geometry = col
            .children()
            .find(|n| n.has_tag_name("geometry"))
            .and_then(|g| g.children().find(|n| n.is_element()))
            .ok_or_else(|| invalid(path, format!("collision `{cname}` has no <geometry>")))?;
        // A mesh is listed, not posed: its <origin> is never read.
        let Some(shape) = primitive_shape(geometry, &cname, path)? else {
            let filename = geometry.attribute("filename").unwrap_or("?");
            meshes.push(format!("{lname}: {filename}"));
            continue;
        };
        let pose = base_from_link * parse_origin(col, path)?;
        collisions.push(Collision {
            name: cname,
            shape,
            pose,
        });
    }
    Ok(())
}

/// The primitive a `<geometry>`'s child element describes; `None` for a `<mesh>`.
fn primitive_shape(
    geometry: roxmltree::Node,
    cname: &str,
    path: &Path,
) -> Result<Option<Shape>, RobotError> {
    let err = |message: String| invalid(path, format!("collision `{cname}`: {message}"));
    let num = |attr: &str| -> Result<f64, RobotError> {
        let v = geometry
            .attribute(attr)
            .ok_or_else(|| err(format!("<{}> has no `{attr}`", geometry.tag_name().name())))?;
        parse_positive(v).ok_or_else(|| err(format!("`{attr}` = `{v}` is not a positive number")))
    };
    let shape = match geometry.tag_name().name() {
        "box" => {
            let v =
                (geometry.attribute("size")).ok_or_else(|| err("<box> has no `size`".into()))?;
            let s = parse_triple(v)
                .filter(|s| s.iter().all(|x| *x > 0.0))
                .ok_or_else(|| err(format!("box size `{v}` is not three positive numbers")))?;
            Shape::Box {
                size_m: Vector3::from(s),
            }
        }
        "cylinder" => Shape::Cylinder {
            radius_m: num("radius")?,
            length_m: num("length")?,
        },
        "sphere" => Shape::Sphere {
            radius_m: num("radius")?,
        },
        "mesh" => return Ok(None),
        other => return Err(err(format!("unknown geometry <{other}>"))),
    };
    Ok(Some(shape))
}

fn link_pose(
    link: &str,
    parent_of: &HashMap<String, (String, Isometry3<f64>)>,
    path: &Path,
) -> Result<Isometry3<f64>, RobotError> {
    let mut pose = Isometry3::identity();
    let mut current = link;
    for _ in 0..=parent_of.len() {
        match parent_of.get(current) {
            None => return Ok(pose),
            Some((parent, parent_from_child)) => {
                pose = parent_from_child * pose;
                current = parent;
            }
        }
    }
    Err(RobotError::Invalid {
        path: path.to_path_buf(),
        message: format!("the joints above link `{link}` form a cycle"),
    })
}

fn parse_origin(node: roxmltree::Node, path: &Path) -> Result<Isometry3<f64>, RobotError> {
    let Some(origin) = node.children().find(|n| n.has_tag_name("origin")) else {
        return Ok(Isometry3::identity());
    };
    let triple = |attr: &str| -> Result<[f64; 3], RobotError> {
        match origin.attribute(attr) {
            None => Ok([0.0; 3]),
            Some(v) => parse_triple(v).ok_or_else(|| RobotError::Invalid {
                path: path.to_path_buf(),
                message: format!(
                    "<origin {attr}=\"{v}\"> in <{} name=\"{}\"> is not three numbers",
                    node.tag_name().name(),
                    node.attribute("name").unwrap_or("?")
                ),
            }),
        }
    };
    let xyz = triple("xyz")?;
    let rpy = triple("rpy")?;
    // URDF rpy: fixed-axis roll about x, then pitch about y, then yaw about z.
    Ok(Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    ))
}

fn parse_triple(v: &str) -> Option<[f64; 3]> {
    let mut it = v.split_whitespace().map(|s| s.parse::<f64>().ok());
    let t = [it.next()??, it.next()??, it.next()??];
    if it.next().is_some() || !t.iter().all(|x| x.is_finite()) {
        return None;
    }
    Some(t)
}

fn parse_positive(v: &str) -> Option<f64> {
    v.trim()
        .parse::<f64>()
        .ok()
        .filter(|x| x.is_finite() && *x > 0.0)
}

/// The area of a simple polygon (shoelace), non-negative.
fn polygon_area(poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    let twice: f64 = (0..n)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum();
    twice.abs() / 2.0
}

/// Andrew's monotone chain; counter-clockwise, no repeated end point.
fn convex_hull(mut pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: &[f64; 2], a: &[f64; 2], b: &[f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(pts.len() * 2);
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for p in iter {
            while hull.len() >= start + 2
                && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(*p);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn turtlebot4_dimensions_match_the_spec() {
        let tb = RobotModel::turtlebot4();
        assert!(tb.meshes.is_empty());
        assert_eq!(tb.collisions.len(), 2 + 1 + 1 + 4 + 1);
        let (lo, hi) = tb.bounds();
        assert!((hi.x - lo.x - 0.342).abs() < 1e-9);
        assert!((hi.y - lo.y - 0.342).abs() < 1e-9);
        assert!((lo.z - 0.005).abs() < 1e-9 && (hi.z - 0.349).abs() < 1e-9);
        // The RPLIDAR sits on the joint origin (-0.04, 0, 0.174).
        let lidar = tb.collisions.iter().find(|c| c.name == "rplidar").unwrap();
        assert!((lidar.pose.translation.vector - Vector3::new(-0.04, 0.0, 0.174)).norm() < 1e-12);
        assert!((tb.footprint_radius_m() - 0.171).abs() < 1e-9);
    }

    #[test]
    fn height_inner_radius_and_width_of_the_turtlebot4() {
        let r = RobotModel::turtlebot4();
        assert!((r.height_m() - 0.349).abs() < 1e-9, "{}", r.height_m());
        // A 64-gon of radius 0.171: inner radius 0.171 cos(π/64), width twice that.
        let inner = 0.171 * (std::f64::consts::PI / 64.0).cos();
        assert!((r.footprint_inner_radius_m() - inner).abs() < 1e-9);
        assert!((r.footprint_min_width_m() - 2.0 * inner).abs() < 1e-9);
        assert!(r.footprint_inner_radius_m() <= r.footprint_radius_m());
    }

    #[test]
    fn the_outer_band_is_where_the_cross_section_is_the_footprint() {
        // TurtleBot 4: the 0.171 m body spans 0.005–0.095 m; the 0.137 m shell above is narrower.
        let (lo, hi) = RobotModel::turtlebot4().outer_band_m().unwrap();
        assert!(
            (lo - 0.005).abs() < 1e-9 && (hi - 0.095).abs() < 1.1e-3,
            "{lo} {hi}"
        );
        // With the payload box (corners 0.1697 m out, within 2 % of the area) the body is still
        // the outer band: above it the box alone is far from the round footprint.
        let payload = RobotModel::from_urdf_str(
            include_str!("../assets/turtlebot4_payload.urdf"),
            Path::new("turtlebot4_payload.urdf"),
        )
        .unwrap();
        let (lo, hi) = payload.outer_band_m().unwrap();
        assert!(lo < 0.01 && (hi - 0.095).abs() < 1e-9, "{lo} {hi}");
        // A box robot: its whole height.
        let urdf = r#"<robot name="b"><link name="base"><collision><origin xyz="0 0 0.2"/>
            <geometry><box size="0.5 0.3 0.4"/></geometry></collision></link></robot>"#;
        let b = RobotModel::from_urdf_str(urdf, Path::new("b.urdf")).unwrap();
        let (lo, hi) = b.outer_band_m().unwrap();
        assert!(lo.abs() < 1e-9 && (hi - 0.4).abs() < 1e-9, "{lo} {hi}");
    }

    #[test]
    fn footprint_is_a_ccw_convex_circle() {
        let fp = RobotModel::turtlebot4().footprint(64);
        assert!(fp.len() >= 32);
        let area: f64 = (0..fp.len())
            .map(|i| {
                let (a, b) = (fp[i], fp[(i + 1) % fp.len()]);
                a[0] * b[1] - a[1] * b[0]
            })
            .sum::<f64>()
            / 2.0;
        let circle = std::f64::consts::PI * 0.171 * 0.171;
        assert!(
            area > 0.0 && (area - circle).abs() / circle < 0.01,
            "{area}"
        );
    }

    #[test]
    fn rotated_primitives_and_meshes() {
        let urdf = r#"<robot name="r">
          <link name="a">
            <collision><origin xyz="1 0 0" rpy="0 1.5707963267948966 0"/>
              <geometry><cylinder radius="0.1" length="1"/></geometry></collision>
            <collision><geometry><mesh filename="package://x/y.stl"/></geometry></collision>
            <collision><origin xyz="0 0 2"/><geometry><sphere radius="0.5"/></geometry></collision>
          </link></robot>"#;
        let m = RobotModel::from_urdf_str(urdf, Path::new("r.urdf")).unwrap();
        assert_eq!(m.meshes, vec!["a: package://x/y.stl".to_string()]);
        let (lo, hi) = m.bounds();
        // Cylinder along x from 0.5 to 1.5; sphere x ±0.5.
        assert!(
            (lo.x + 0.5).abs() < 1e-9 && (hi.x - 1.5).abs() < 1e-9,
            "{lo} {hi}"
        );
        assert!((hi.z - 2.5).abs() < 1e-9 && (lo.z + 0.1).abs() < 1e-9);
    }

    #[test]
    fn bad_urdfs_are_named_errors() {
        let p = Path::new("bad.urdf");
        for (text, needle) in [
            ("<robot", "not XML"),
            ("<link/>", "expected <robot>"),
            ("<robot><link name=\"a\"/></robot>", "no box"),
            (
                "<robot><link name=\"a\"><collision><geometry><box size=\"1 2\"/></geometry></collision></link></robot>",
                "box size",
            ),
            (
                "<robot><link name=\"a\"><collision><geometry><cylinder radius=\"-1\" length=\"1\"/></geometry></collision></link></robot>",
                "radius",
            ),
            (
                "<robot><joint name=\"j\"><parent link=\"a\"/><child link=\"b\"/></joint><joint name=\"k\"><parent link=\"b\"/><child link=\"a\"/></joint><link name=\"a\"><collision><geometry><sphere radius=\"1\"/></geometry></collision></link></robot>",
                "cycle",
            ),
        ] {
            let e = RobotModel::from_urdf_str(text, p).unwrap_err().to_string();
            assert!(e.contains("bad.urdf") && e.contains(needle), "{e}");
        }
    }
}
