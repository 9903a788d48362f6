//! Multi-object tracking metrics (docs/tracker.md, "Multi-object metrics"): the CLEAR MOT counts
//! and scores (MOTA, MOTP, ID switches), fragmentations, and the identity measures IDF1, IDP, IDR,
//! for several robots and several tracks per frame.
//!
//! Takes, per frame, the robots present in the truth (robot id, floor-frame x, y) and the tracker's
//! hypotheses (track id, x, y), as [`MotFrame`]s, and the gate [`EvalOptions::gate_m`] (0.25 m, the
//! single-robot evaluation's gate); gives the counts and scores as [`MotMetrics`]. Pure: no I/O. An
//! input that cannot be scored (the gate not a positive finite distance, a frame listed twice, an
//! id twice in one frame, a position that is not finite) is a [`MotError`] naming the key and the
//! frame.
//!
//! A pair is *within the gate* when the Euclidean distance between the true and the estimated
//! centre is ≤ `gate_m` (the single-robot evaluation's rule). Frames are taken in `frame` order,
//! whatever their order in the slice.
//!
//! **Matching per frame**, as CLEAR MOT prescribes (Bernardin & Stiefelhagen 2008, "Evaluating
//! Multiple Object Tracking Performance: The CLEAR MOT Metrics", EURASIP J. Image Video Process.):
//! (1) every correspondence (robot, track) of the previous listed frame is kept when both are
//! present again and still within the gate, even if another hypothesis is nearer; (2) the robots
//! and tracks left are matched by the Hungarian method ([`Assigner`]) on the distance, pairs beyond
//! the gate forbidden: the most pairs possible, and among those the least total distance (what a
//! forbidden pair at an infinite cost gives, as in the MOTChallenge development kit and
//! py-motmetrics). List every frame, empty ones too: "previous" is the previous entry, not
//! `frame − 1`.
//!
//! **Counts** (GT = Σ over frames of the robots present):
//! - `matches`: the pairs made (c_t summed, ID switches included); `misses` (FN): robots present
//!   and not matched; `false_positives` (FP): hypotheses not matched.
//! - `id_switches` (IDSW): a robot matched to a different track than at its previous match, however
//!   many frames ago that was (Milan et al. 2016, "MOT16: A Benchmark for Multi-Object Tracking",
//!   arXiv:1603.00831: against the last known assignment; the development kit's `CLEAR_MOT_HUN`
//!   does the same). A robot's first match is no switch.
//! - `fragmentations` (FM): each time a robot's status goes from tracked (matched) to untracked
//!   (present, not matched) and tracking resumes later, with any track (Li, Huang & Nevatia 2009,
//!   "Learning to Associate: HybridBoosted Multi-Target Tracker for Crowded Scene", CVPR: the times
//!   a trajectory is interrupted; MOT16's definition; py-motmetrics' `num_fragmentations`). A gap
//!   of several frames is one fragmentation; frames where the robot is absent from the truth
//!   neither interrupt nor resume; a track lost for good is no fragmentation.
//!
//! **Scores** (`None` where the denominator is 0):
//! - MOTA = 1 − (FN + FP + IDSW) / GT, in (−∞, 1]: `None` without truth.
//! - MOTP = Σ distance of the matches / `matches`, in metres (B&S's MOTP with distances: lower is
//!   better): `None` without matches.
//! - IDF1, IDP, IDR (Ristani et al. 2016, "Performance Measures and a Data Set for Multi-Target,
//!   Multi-Camera Tracking", ECCV workshops): whole robot trajectories and whole track trajectories
//!   are paired one to one, once for the run, so that the number of frames where a pair is within
//!   the gate (IDTP) is largest. IDFN = GT − IDTP, IDFP = (hypotheses over all frames) − IDTP;
//!   IDP = IDTP / (IDTP + IDFP), IDR = IDTP / (IDTP + IDFN), IDF1 = 2 IDTP / (2 IDTP + IDFP +
//!   IDFN). No truth but tracks: IDP = IDF1 = 0, IDR `None`; truth but no tracks: IDR = IDF1 = 0,
//!   IDP `None`; neither: all `None`.
//!
//! No frames at all gives zero counts and every score `None`.

use std::collections::{BTreeMap, HashMap};

use serde::Serialize;

use super::EvalOptions;
use crate::track::Assigner;

/// One frame's truth and hypotheses (floor frame, metres).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MotFrame {
    pub frame: usize,
    /// The robots present: (robot id, [x, y]).
    pub truth: Vec<(u32, [f64; 2])>,
    /// The tracker's hypotheses: (track id, [x, y]).
    pub tracks: Vec<(u64, [f64; 2])>,
}

/// A run's multi-object metrics (module docs for the definitions); `None` where undefined.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct MotMetrics {
    /// Frames scored.
    pub frames: usize,
    /// Distinct robot ids in the truth.
    pub truth_objects: usize,
    /// Distinct track ids among the hypotheses.
    pub track_ids: usize,
    /// GT: robots present, summed over frames.
    pub truth_count: usize,
    /// Hypotheses, summed over frames.
    pub hypothesis_count: usize,
    /// Robot–track pairs made by the per-frame matching, ID switches included.
    pub matches: usize,
    /// FN: robots present and not matched.
    pub misses: usize,
    /// FP: hypotheses not matched.
    pub false_positives: usize,
    /// IDSW: matches to a different track than the robot's previous match.
    pub id_switches: usize,
    /// FM: interruptions of a robot's tracked status that tracking later resumes.
    pub fragmentations: usize,
    /// 1 − (FN + FP + IDSW) / GT.
    pub mota: Option<f64>,
    /// Mean distance of the matches (m).
    pub motp_m: Option<f64>,
    /// Frames within the gate of the globally paired trajectories.
    pub idtp: usize,
    /// Hypotheses not counted in IDTP.
    pub idfp: usize,
    /// Truth not counted in IDTP.
    pub idfn: usize,
    /// 2 IDTP / (2 IDTP + IDFP + IDFN).
    pub idf1: Option<f64>,
    /// IDTP / (IDTP + IDFP).
    pub idp: Option<f64>,
    /// IDTP / (IDTP + IDFN).
    pub idr: Option<f64>,
    /// The global pairing behind IDTP: (robot id, track id), by robot id; only pairs that share a
    /// frame within the gate (a robot left without a track is not listed).
    pub id_matches: Vec<(u32, u64)>,
}

/// An input [`mot_metrics`] cannot score.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MotError {
    #[error("gate_m must be a positive finite distance in metres, got {gate_m}")]
    InvalidGate { gate_m: f64 },
    #[error("frame {frame} appears twice")]
    DuplicateFrame { frame: usize },
    /// `side` is `truth` or `tracks`, the field of [`MotFrame`]; a robot id is shown as it is.
    #[error("frame {frame}: {side} id {id} appears twice")]
    DuplicateId {
        frame: usize,
        side: &'static str,
        id: u64,
    },
    #[error("frame {frame}: {side} id {id} is at ({x}, {y}), not a finite position")]
    NonFinitePosition {
        frame: usize,
        side: &'static str,
        id: u64,
        x: f64,
        y: f64,
    },
}

/// Whether a robot is tracked now, or was tracked and has since been missed (for FM).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Status {
    Tracked,
    Interrupted,
}

/// Scores `frames` with the gate `options.gate_m` (module docs).
///
/// ```
/// use startrack::eval::{EvalOptions, MotFrame, mot_metrics};
/// // One robot, tracked by track 7 at 0.1 m in the first frame and missed in the second.
/// let frames = [
///     MotFrame { frame: 0, truth: vec![(1, [2.0, 0.0])], tracks: vec![(7, [2.1, 0.0])] },
///     MotFrame { frame: 1, truth: vec![(1, [2.0, 0.0])], tracks: vec![] },
/// ];
/// let m = mot_metrics(&frames, &EvalOptions::default())?;
/// assert_eq!((m.matches, m.misses, m.false_positives), (1, 1, 0));
/// assert_eq!(m.mota, Some(0.5));
/// assert!((m.motp_m.unwrap() - 0.1).abs() < 1e-12);
/// # Ok::<(), startrack::eval::MotError>(())
/// ```
pub fn mot_metrics(frames: &[MotFrame], options: &EvalOptions) -> Result<MotMetrics, MotError> {
    score(frames, options, None)
}

/// One frame's robot–track pairs, as the per-frame matching made them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FrameMatches {
    pub frame: usize,
    /// (robot id, track id), in the order of the frame's truth.
    pub pairs: Vec<(u32, u64)>,
}

/// [`mot_metrics`], and the pairs of every frame (in frame order): where each ID switch and
/// fragmentation happened, for an analysis by time (a crossing's switches, say).
pub fn mot_matches(
    frames: &[MotFrame],
    options: &EvalOptions,
) -> Result<(MotMetrics, Vec<FrameMatches>), MotError> {
    let mut matches = Vec::with_capacity(frames.len());
    let m = score(frames, options, Some(&mut matches))?;
    Ok((m, matches))
}

/// The metrics; with `record`, each frame's pairs pushed to it.
fn score(
    frames: &[MotFrame],
    options: &EvalOptions,
    mut record: Option<&mut Vec<FrameMatches>>,
) -> Result<MotMetrics, MotError> {
    let gate_m = options.gate_m;
    if !(gate_m.is_finite() && gate_m > 0.0) {
        return Err(MotError::InvalidGate { gate_m });
    }
    let mut order: Vec<&MotFrame> = frames.iter().collect();
    order.sort_by_key(|f| f.frame);
    if let Some(w) = order.windows(2).find(|w| w[0].frame == w[1].frame) {
        return Err(MotError::DuplicateFrame { frame: w[0].frame });
    }
    for f in &order {
        check_frame(f)?;
    }

    let mut m = MotMetrics {
        frames: order.len(),
        ..MotMetrics::default()
    };
    let mut assigner = Assigner::default();
    let (mut costs, mut chosen) = (Vec::new(), Vec::new());
    // The previous frame's pairs, each robot's last track, and its FM status.
    let mut previous: Vec<(u32, u64)> = Vec::new();
    let mut last_track: HashMap<u32, u64> = HashMap::new();
    let mut status: HashMap<u32, Status> = HashMap::new();
    let mut distance_sum_m = 0.0;
    // For the identity measures: frames per robot, per track, and within the gate per pair.
    let mut truth_frames: BTreeMap<u32, usize> = BTreeMap::new();
    let mut track_frames: BTreeMap<u64, usize> = BTreeMap::new();
    let mut overlap: HashMap<(u32, u64), usize> = HashMap::new();

    for f in order {
        let distance = |i: usize, j: usize| {
            let (a, b) = (f.truth[i].1, f.tracks[j].1);
            (a[0] - b[0]).hypot(a[1] - b[1])
        };
        // matched[i]: the hypothesis (index) robot i is paired with.
        let mut matched: Vec<Option<usize>> = vec![None; f.truth.len()];
        let mut taken = vec![false; f.tracks.len()];
        // (1) The previous frame's pairs that still hold.
        for &(robot, track) in &previous {
            let i = f.truth.iter().position(|t| t.0 == robot);
            let j = f.tracks.iter().position(|h| h.0 == track);
            if let (Some(i), Some(j)) = (i, j)
                && distance(i, j) <= gate_m
            {
                matched[i] = Some(j);
                taken[j] = true;
            }
        }
        // (2) The Hungarian method on the rest. Costs are distance / gate, in [0, 1], so a miss
        // costing `rows + 1` is dearer than any change of the total distance that one more pair
        // could need (at most `rows`): the most pairs first, then the least distance.
        let rows: Vec<usize> = (0..f.truth.len())
            .filter(|&i| matched[i].is_none())
            .collect();
        let cols: Vec<usize> = (0..f.tracks.len()).filter(|&j| !taken[j]).collect();
        costs.clear();
        for &i in &rows {
            for &j in &cols {
                let d = distance(i, j);
                costs.push((d <= gate_m).then_some(d / gate_m));
            }
        }
        assigner.assign(
            &costs,
            rows.len(),
            cols.len(),
            (rows.len() + 1) as f64,
            &mut chosen,
        );
        for (&i, c) in rows.iter().zip(&chosen) {
            if let Some(c) = *c {
                matched[i] = Some(cols[c]);
            }
        }

        previous.clear();
        for (i, &(robot, _)) in f.truth.iter().enumerate() {
            let Some(j) = matched[i] else {
                m.misses += 1;
                if let Some(s) = status.get_mut(&robot) {
                    *s = Status::Interrupted;
                }
                continue;
            };
            let track = f.tracks[j].0;
            m.matches += 1;
            distance_sum_m += distance(i, j);
            if last_track.insert(robot, track).is_some_and(|t| t != track) {
                m.id_switches += 1;
            }
            if status.insert(robot, Status::Tracked) == Some(Status::Interrupted) {
                m.fragmentations += 1;
            }
            previous.push((robot, track));
        }
        m.false_positives += f.tracks.len() - previous.len();
        if let Some(r) = record.as_deref_mut() {
            r.push(FrameMatches {
                frame: f.frame,
                pairs: previous.clone(),
            });
        }

        for (i, &(robot, _)) in f.truth.iter().enumerate() {
            *truth_frames.entry(robot).or_default() += 1;
            for (j, &(track, _)) in f.tracks.iter().enumerate() {
                if distance(i, j) <= gate_m {
                    *overlap.entry((robot, track)).or_default() += 1;
                }
            }
        }
        for &(track, _) in &f.tracks {
            *track_frames.entry(track).or_default() += 1;
        }
    }

    m.truth_objects = truth_frames.len();
    m.track_ids = track_frames.len();
    m.truth_count = truth_frames.values().sum();
    m.hypothesis_count = track_frames.values().sum();
    m.mota = (m.truth_count > 0).then(|| {
        1.0 - (m.misses + m.false_positives + m.id_switches) as f64 / m.truth_count as f64
    });
    m.motp_m = (m.matches > 0).then(|| distance_sum_m / m.matches as f64);

    let robots: Vec<u32> = truth_frames.into_keys().collect();
    let tracks: Vec<u64> = track_frames.into_keys().collect();
    m.id_matches = identity_pairs(&robots, &tracks, &overlap, &mut assigner);
    m.idtp = m.id_matches.iter().map(|p| overlap[p]).sum();
    m.idfn = m.truth_count - m.idtp;
    m.idfp = m.hypothesis_count - m.idtp;
    m.idp = ratio(m.idtp, m.idtp + m.idfp);
    m.idr = ratio(m.idtp, m.idtp + m.idfn);
    m.idf1 = ratio(2 * m.idtp, 2 * m.idtp + m.idfp + m.idfn);
    Ok(m)
}

/// The one-to-one pairing of robots with tracks that maximises the summed overlap (frames within
/// the gate), by robot id; pairs without overlap are never made.
///
/// Ristani et al. pad the `robots × tracks` matrix to a square with a "false negative" node per
/// robot and a "false positive" node per track, and minimise IDFN + IDFP; a pair (r, h) costs
/// |r| + |h| − 2·overlap, r's false negative node |r|, h's false positive node |h|. Whatever the
/// pairing, the total is Σ|r| + Σ|h| − 2·Σ overlap of the pairs made, so minimising it is
/// maximising Σ overlap. [`Assigner`] minimises with costs ≥ 0 and a private "miss" per row: with
/// M the largest overlap, a pair costs M − overlap and a miss M, so the total is M·rows − Σ overlap
/// of the pairs made, minimal exactly when that sum is largest (a pair with zero overlap would cost
/// as much as a miss and add nothing; it is forbidden, so it is never reported). The costs are
/// integers well below 2⁵³, exact in f64.
fn identity_pairs(
    robots: &[u32],
    tracks: &[u64],
    overlap: &HashMap<(u32, u64), usize>,
    assigner: &mut Assigner,
) -> Vec<(u32, u64)> {
    let Some(&most) = overlap.values().max() else {
        return Vec::new();
    };
    let costs: Vec<Option<f64>> = robots
        .iter()
        .flat_map(|&r| {
            tracks
                .iter()
                .map(move |&h| overlap.get(&(r, h)).map(|&o| (most - o) as f64))
        })
        .collect();
    let mut chosen = Vec::new();
    assigner.assign(&costs, robots.len(), tracks.len(), most as f64, &mut chosen);
    robots
        .iter()
        .zip(chosen)
        .filter_map(|(&r, c)| c.map(|c| (r, tracks[c])))
        .collect()
}

fn check_frame(f: &MotFrame) -> Result<(), MotError> {
    let truth = f.truth.iter().map(|&(id, p)| (u64::from(id), p));
    let tracks = f.tracks.iter().map(|&(id, p)| (id, p));
    check_side(f.frame, "truth", truth)?;
    check_side(f.frame, "tracks", tracks)
}

fn check_side(
    frame: usize,
    side: &'static str,
    objects: impl Iterator<Item = (u64, [f64; 2])>,
) -> Result<(), MotError> {
    let mut ids = Vec::new();
    for (id, [x, y]) in objects {
        if !(x.is_finite() && y.is_finite()) {
            return Err(MotError::NonFinitePosition {
                frame,
                side,
                id,
                x,
                y,
            });
        }
        ids.push(id);
    }
    ids.sort_unstable();
    match ids.windows(2).find(|w| w[0] == w[1]) {
        Some(w) => Err(MotError::DuplicateId {
            frame,
            side,
            id: w[0],
        }),
        None => Ok(()),
    }
}

fn ratio(a: usize, b: usize) -> Option<f64> {
    (b > 0).then(|| a as f64 / b as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn frame(frame: usize, truth: &[(u32, [f64; 2])], tracks: &[(u64, [f64; 2])]) -> MotFrame {
        MotFrame {
            frame,
            truth: truth.to_vec(),
            tracks: tracks.to_vec(),
        }
    }

    fn score(frames: &[MotFrame]) -> MotMetrics {
        mot_metrics(frames, &EvalOptions::default()).unwrap()
    }

    fn close(a: Option<f64>, b: f64) -> bool {
        a.is_some_and(|a| (a - b).abs() < 1e-12)
    }

    #[test]
    fn the_gate_is_the_single_robot_evaluations() {
        assert_eq!(EvalOptions::default().gate_m, 0.25);
    }

    #[test]
    fn perfect_tracking() {
        // Two robots, 5 frames, each followed by its own track 1 cm off in x.
        // GT = 10, 10 matches, FN = FP = IDSW = FM = 0: MOTA = 1, MOTP = 0.01 m.
        // IDTP = 10 (pairs (1, 10) and (2, 20), 5 frames each), IDFP = IDFN = 0:
        // IDF1 = IDP = IDR = 1.
        let frames: Vec<MotFrame> = (0..5)
            .map(|t| {
                let x = 0.1 * t as f64;
                frame(
                    t,
                    &[(1, [x, 0.0]), (2, [x, 2.0])],
                    &[(10, [x + 0.01, 0.0]), (20, [x + 0.01, 2.0])],
                )
            })
            .collect();
        let m = score(&frames);
        assert_eq!((m.frames, m.truth_objects, m.track_ids), (5, 2, 2));
        assert_eq!((m.truth_count, m.hypothesis_count, m.matches), (10, 10, 10));
        assert_eq!(
            (m.misses, m.false_positives, m.id_switches, m.fragmentations),
            (0, 0, 0, 0)
        );
        assert_eq!(m.mota, Some(1.0));
        assert!(close(m.motp_m, 0.01));
        assert_eq!((m.idtp, m.idfp, m.idfn), (10, 0, 0));
        assert_eq!((m.idf1, m.idp, m.idr), (Some(1.0), Some(1.0), Some(1.0)));
        assert_eq!(m.id_matches, [(1, 10), (2, 20)]);
    }

    /// Robots 1 and 2 drive towards each other along y = ±0.05 m, x₁ = −1.5 + 0.5t and
    /// x₂ = 1.5 − 0.5t for t = 0..=7, passing at t = 3 (0.1 m apart). Track 10 sits on robot 1 and
    /// track 20 on robot 2 for t ≤ 2; from t = 3 on the tracker has swapped them: 10 on robot 2, 20
    /// on robot 1.
    fn crossing() -> Vec<MotFrame> {
        (0..8)
            .map(|t| {
                let x = 0.5 * t as f64 - 1.5;
                let (p1, p2) = ([x, 0.05], [-x, -0.05]);
                let tracks = if t <= 2 {
                    [(10, p1), (20, p2)]
                } else {
                    [(10, p2), (20, p1)]
                };
                frame(t, &[(1, p1), (2, p2)], &tracks)
            })
            .collect()
    }

    #[test]
    fn crossing_robots_with_swapped_ids() {
        // t = 3: the pairs (1, 10) and (2, 20) of t = 2 are 0.1 m apart, within the gate: kept
        // (CLEAR MOT step 1), no switch yet, distance 0.1 each. t = 4: robot 1 and track 10 are
        // 1 m apart, the pairs break; the Hungarian pairs (1, 20) and (2, 10) at 0: IDSW = 2.
        // Later frames keep these pairs. GT = 16, 16 matches, FN = FP = 0:
        // MOTA = 1 − 2/16 = 0.875; MOTP = (0.1 + 0.1) / 16 = 0.0125 m. FM = 0: never untracked.
        // Identity: within the gate, (1, 10) share t = 0..=3 (4 frames), (1, 20) t = 3..=7 (5),
        // (2, 20) 4 and (2, 10) 5; the best pairing is (1, 20) + (2, 10): IDTP = 10,
        // IDFN = 16 − 10 = 6, IDFP = 16 − 10 = 6, IDF1 = 20 / 32 = 0.625, IDP = IDR = 10/16.
        let m = score(&crossing());
        assert_eq!(
            (m.truth_count, m.matches, m.misses, m.false_positives),
            (16, 16, 0, 0)
        );
        assert_eq!((m.id_switches, m.fragmentations), (2, 0));
        assert!(close(m.mota, 0.875));
        assert!(close(m.motp_m, 0.0125));
        assert_eq!((m.idtp, m.idfp, m.idfn), (10, 6, 6));
        assert!(close(m.idf1, 0.625) && close(m.idp, 0.625) && close(m.idr, 0.625));
        assert_eq!(m.id_matches, [(1, 20), (2, 10)]);
    }

    #[test]
    fn frames_are_scored_in_frame_order_whatever_the_slice_order() {
        let mut frames = crossing();
        frames.reverse();
        frames.swap(1, 5);
        assert_eq!(score(&frames), score(&crossing()));
    }

    /// One robot at (1, 0) for t = 0..=9, tracked exactly for t ≤ 2 by track 10 and for t ≥ 6 by
    /// `resumed`, with no hypothesis for t = 3..=5.
    fn lost_for_three_frames(resumed: u64) -> Vec<MotFrame> {
        (0..10)
            .map(|t| {
                let tracks: &[(u64, [f64; 2])] = match t {
                    0..=2 => &[(10, [1.0, 0.0])],
                    3..=5 => &[],
                    _ => &[(resumed, [1.0, 0.0])],
                };
                frame(t, &[(1, [1.0, 0.0])], tracks)
            })
            .collect()
    }

    #[test]
    fn a_track_lost_and_reacquired_with_the_same_id() {
        // GT = 10, 7 matches, FN = 3 (t = 3..=5), FP = 0. FM = 1 (tracked → untracked at t = 3,
        // resumed at t = 6), IDSW = 0 (track 10 again). MOTA = 1 − 3/10 = 0.7.
        // Identity: (1, 10) share 7 frames: IDTP = 7, IDFN = 3, IDFP = 0; IDF1 = 14/17, IDP = 1,
        // IDR = 0.7.
        let m = score(&lost_for_three_frames(10));
        assert_eq!(
            (m.truth_count, m.matches, m.misses, m.false_positives),
            (10, 7, 3, 0)
        );
        assert_eq!((m.fragmentations, m.id_switches), (1, 0));
        assert!(close(m.mota, 0.7));
        assert_eq!((m.idtp, m.idfp, m.idfn), (7, 0, 3));
        assert!(close(m.idf1, 14.0 / 17.0) && close(m.idp, 1.0) && close(m.idr, 0.7));
    }

    #[test]
    fn a_track_lost_and_reacquired_with_a_new_id() {
        // As above, but track 11 resumes: the same FN = 3 and FM = 1, and IDSW = 1 (robot 1's
        // previous match, 3 frames earlier, was track 10). MOTA = 1 − (3 + 0 + 1)/10 = 0.6.
        // Identity: (1, 10) share 3 frames, (1, 11) 4; robot 1 gets track 11: IDTP = 4, IDFN = 6,
        // IDFP = 7 − 4 = 3; IDF1 = 8 / (8 + 3 + 6) = 8/17, IDP = 4/7, IDR = 0.4.
        let m = score(&lost_for_three_frames(11));
        assert_eq!((m.matches, m.misses, m.false_positives), (7, 3, 0));
        assert_eq!((m.fragmentations, m.id_switches), (1, 1));
        assert!(close(m.mota, 0.6));
        assert_eq!((m.idtp, m.idfp, m.idfn), (4, 3, 6));
        assert!(close(m.idf1, 8.0 / 17.0) && close(m.idp, 4.0 / 7.0) && close(m.idr, 0.4));
        assert_eq!(m.id_matches, [(1, 11)]);
    }

    #[test]
    fn a_robot_absent_from_the_truth_is_no_interruption() {
        // Robot and track both gone for t = 3..=5 (the robot left the view): GT = 7, 7 matches,
        // nothing missed, so no fragmentation; MOTA = 1.
        let mut frames = lost_for_three_frames(10);
        for f in &mut frames[3..6] {
            f.truth.clear();
        }
        let m = score(&frames);
        assert_eq!((m.truth_count, m.matches, m.misses), (7, 7, 0));
        assert_eq!((m.fragmentations, m.id_switches, m.mota), (0, 0, Some(1.0)));
    }

    #[test]
    fn a_false_positive_track() {
        // Robot 1 tracked exactly by track 10 for t = 0..=3; clutter track 99 at (3, 3), far from
        // it, in t = 1 and 2. GT = 4, 4 matches, FP = 2: MOTA = 1 − 2/4 = 0.5.
        // Identity: IDTP = 4 (1, 10), hypotheses = 6, IDFP = 2, IDFN = 0; IDF1 = 8 / (8 + 2) = 0.8,
        // IDP = 4/6, IDR = 1.
        let frames: Vec<MotFrame> = (0..4)
            .map(|t| {
                let mut tracks = vec![(10, [1.0, 0.0])];
                if t == 1 || t == 2 {
                    tracks.push((99, [3.0, 3.0]));
                }
                frame(t, &[(1, [1.0, 0.0])], &tracks)
            })
            .collect();
        let m = score(&frames);
        assert_eq!(
            (m.truth_count, m.matches, m.misses, m.false_positives),
            (4, 4, 0, 2)
        );
        assert_eq!((m.track_ids, m.hypothesis_count), (2, 6));
        assert!(close(m.mota, 0.5));
        assert_eq!((m.idtp, m.idfp, m.idfn), (4, 2, 0));
        assert!(close(m.idf1, 0.8) && close(m.idp, 4.0 / 6.0) && close(m.idr, 1.0));
        assert_eq!(m.id_matches, [(1, 10)]);
    }

    #[test]
    fn a_missed_robot() {
        // Robots 1 and 2 for t = 0..=3; only robot 1 is tracked (track 10, exact). GT = 8,
        // 4 matches, FN = 4, FP = 0: MOTA = 0.5. FM = 0: robot 2 was never tracked.
        // Identity: IDTP = 4, IDFN = 4, IDFP = 0; IDF1 = 8 / 12, IDP = 1, IDR = 0.5.
        let frames: Vec<MotFrame> = (0..4)
            .map(|t| frame(t, &[(1, [1.0, 0.0]), (2, [2.0, 1.0])], &[(10, [1.0, 0.0])]))
            .collect();
        let m = score(&frames);
        assert_eq!(
            (m.truth_count, m.matches, m.misses, m.false_positives),
            (8, 4, 4, 0)
        );
        assert_eq!((m.fragmentations, m.truth_objects), (0, 2));
        assert!(close(m.mota, 0.5));
        assert_eq!((m.idtp, m.idfp, m.idfn), (4, 0, 4));
        assert!(close(m.idf1, 8.0 / 12.0) && close(m.idp, 1.0) && close(m.idr, 0.5));
        assert_eq!(m.id_matches, [(1, 10)]);
    }

    #[test]
    fn a_track_beyond_the_gate_is_a_false_positive_and_a_miss() {
        // 0.3 m > 0.25 m: no match; FN = 1, FP = 1, GT = 1: MOTA = 1 − 2 = −1, MOTP undefined.
        // Identity: no frame within the gate, IDTP = 0, IDF1 = IDP = IDR = 0.
        let m = score(&[frame(0, &[(1, [1.0, 0.0])], &[(10, [1.3, 0.0])])]);
        assert_eq!((m.matches, m.misses, m.false_positives), (0, 1, 1));
        assert_eq!((m.mota, m.motp_m), (Some(-1.0), None));
        assert_eq!((m.idtp, m.idfp, m.idfn), (0, 1, 1));
        assert_eq!((m.idf1, m.idp, m.idr), (Some(0.0), Some(0.0), Some(0.0)));
        assert!(m.id_matches.is_empty());
        // Exactly at the gate (1.25 − 1.0 = 0.25, exact in binary) is within it.
        let m = score(&[frame(0, &[(1, [1.0, 0.0])], &[(10, [1.25, 0.0])])]);
        assert_eq!((m.matches, m.misses, m.false_positives), (1, 0, 0));
    }

    #[test]
    fn an_existing_correspondence_is_kept_though_another_hypothesis_is_nearer() {
        // t = 0: robot 1 at the origin, track 10 at 0.2 m: matched.
        // t = 1: track 10 still at 0.2 m, track 11 at 0.01 m. (1, 10) is within the gate, so it is
        //        kept (B&S step 1); 11 is a false positive. A nearest-neighbour matcher would take
        //        11 and count a switch.
        // t = 2: track 10 at 0.3 m, beyond the gate: the pair breaks, 11 is matched: IDSW = 1,
        //        10 is a false positive.
        // GT = 3, 3 matches, FN = 0, FP = 2, IDSW = 1: MOTA = 1 − 3/3 = 0;
        // MOTP = (0.2 + 0.2 + 0.01) / 3. Identity: (1, 10) and (1, 11) both share 2 frames (t = 1
        // has both within the gate): IDTP = 2, hypotheses 5, IDFP = 3, IDFN = 1; IDF1 = 4/8 = 0.5.
        let origin = [(1, [0.0, 0.0])];
        let frames = [
            frame(0, &origin, &[(10, [0.2, 0.0])]),
            frame(1, &origin, &[(10, [0.2, 0.0]), (11, [0.01, 0.0])]),
            frame(2, &origin, &[(10, [0.3, 0.0]), (11, [0.01, 0.0])]),
        ];
        let m = score(&frames);
        assert_eq!((m.matches, m.misses, m.false_positives), (3, 0, 2));
        assert_eq!((m.id_switches, m.fragmentations), (1, 0));
        assert!(close(m.mota, 0.0));
        assert!(close(m.motp_m, 0.41 / 3.0));
        assert_eq!((m.idtp, m.idfp, m.idfn), (2, 3, 1));
        assert!(close(m.idf1, 0.5));
    }

    #[test]
    fn the_frame_matching_makes_the_most_pairs_before_the_least_distance() {
        // Robot A at the origin, B at (0.25, 0); track 1 at (0.01, 0): 0.01 from A, 0.24 from B;
        // track 2 at (−0.24, 0): 0.24 from A, 0.49 from B (beyond the gate). Taking A–1 (0.01)
        // would leave B and 2 unmatched; CLEAR MOT pairs A–2 and B–1 (0.24 each): 2 matches,
        // MOTP = 0.24 m.
        let m = score(&[frame(
            0,
            &[(1, [0.0, 0.0]), (2, [0.25, 0.0])],
            &[(1, [0.01, 0.0]), (2, [-0.24, 0.0])],
        )]);
        assert_eq!((m.matches, m.misses, m.false_positives), (2, 0, 0));
        assert!(m.motp_m.is_some_and(|d| (d - 0.24).abs() < 1e-9));
    }

    #[test]
    fn empty_inputs() {
        // No frames: zero counts, every score undefined.
        let m = score(&[]);
        assert_eq!(m, MotMetrics::default());
        // Frames with nothing in them: the same, but counted as frames.
        let m = score(&[frame(0, &[], &[]), frame(1, &[], &[])]);
        assert_eq!(m.frames, 2);
        assert_eq!(
            (m.mota, m.motp_m, m.idf1, m.idp, m.idr),
            (None, None, None, None, None)
        );
        // Tracks but no truth: GT = 0, MOTA undefined; every hypothesis an FP, IDP = IDF1 = 0.
        let m = score(&[frame(0, &[], &[(10, [1.0, 0.0])])]);
        assert_eq!((m.false_positives, m.mota, m.idr), (1, None, None));
        assert_eq!((m.idf1, m.idp), (Some(0.0), Some(0.0)));
        // Truth but no tracks: MOTA = 1 − 1/1 = 0, IDR = IDF1 = 0, IDP undefined.
        let m = score(&[frame(0, &[(1, [1.0, 0.0])], &[])]);
        assert_eq!((m.misses, m.mota, m.idp), (1, Some(0.0), None));
        assert_eq!((m.idf1, m.idr), (Some(0.0), Some(0.0)));
    }

    #[test]
    fn inputs_that_cannot_be_scored_are_errors_naming_the_key() {
        for gate_m in [0.0, -0.25, f64::NAN, f64::INFINITY] {
            let options = EvalOptions {
                gate_m,
                ..EvalOptions::default()
            };
            let err = mot_metrics(&[], &options).unwrap_err();
            assert!(err.to_string().starts_with("gate_m must be"), "{err}");
        }
        let f = frame(3, &[(1, [0.0, 0.0])], &[]);
        let err = mot_metrics(&[f.clone(), f], &EvalOptions::default()).unwrap_err();
        assert_eq!(err, MotError::DuplicateFrame { frame: 3 });
        let twice = frame(4, &[], &[(7, [0.0, 0.0]), (7, [1.0, 0.0])]);
        let err = mot_metrics(&[twice], &EvalOptions::default()).unwrap_err();
        assert_eq!(err.to_string(), "frame 4: tracks id 7 appears twice");
        let nan = frame(5, &[(2, [f64::NAN, 0.0])], &[]);
        let err = mot_metrics(&[nan], &EvalOptions::default()).unwrap_err();
        assert!(
            err.to_string()
                .starts_with("frame 5: truth id 2 is at (NaN, 0)"),
            "{err}"
        );
    }

    #[test]
    fn idtp_is_the_best_one_to_one_pairing_by_brute_force() {
        // Random runs of 3 robots and 4 tracks: IDTP must equal the largest summed overlap over
        // every one-to-one partial pairing, counted here independently of the module.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for _ in 0..300 {
            let frames: Vec<MotFrame> = (0..6)
                .map(|t| {
                    let mut p = || [rng.random_range(0.0..0.6), rng.random_range(0.0..0.6)];
                    let truth: Vec<(u32, [f64; 2])> = (0..3u32).map(|r| (r, p())).collect();
                    let tracks: Vec<(u64, [f64; 2])> = (0..4u64).map(|h| (h, p())).collect();
                    MotFrame {
                        frame: t,
                        truth,
                        tracks,
                    }
                })
                .collect();
            let mut ov = [[0usize; 4]; 3];
            for f in &frames {
                for &(r, a) in &f.truth {
                    for &(h, b) in &f.tracks {
                        if (a[0] - b[0]).hypot(a[1] - b[1]) <= 0.25 {
                            ov[r as usize][h as usize] += 1;
                        }
                    }
                }
            }
            fn best(r: usize, used: &mut [bool; 4], ov: &[[usize; 4]; 3]) -> usize {
                if r == 3 {
                    return 0;
                }
                let mut b = best(r + 1, used, ov);
                for h in 0..4 {
                    if !used[h] {
                        used[h] = true;
                        b = b.max(ov[r][h] + best(r + 1, used, ov));
                        used[h] = false;
                    }
                }
                b
            }
            let m = score(&frames);
            assert_eq!(m.idtp, best(0, &mut [false; 4], &ov));
            assert_eq!(m.idfn + m.idtp, 18);
            assert_eq!(m.idfp + m.idtp, 24);
        }
    }
}
