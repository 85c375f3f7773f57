//! Point-cloud morphology of a positive set `A` by a negative set `B` with a ball of radius `r`
//! (paper §III-C, "PointMorpho"; reference `network-annotation-sim.md` §8.4.5 and
//! `slam-ray-teb.md` §3, `utils/sparse_morpho.py`).
//!
//! With `N_r(X; Y) = { p ∈ X | ∃ q ∈ Y: ‖p − q‖ ≤ r }` (the points of `X` within `r` of `Y`),
//! the operators treat `A ∪ B` as a two-colour partition and return the new positive set as
//! masks over `A` and over `B`:
//! - dilation `D_r(A, B) = A ∪ N_r(B; A)`: negatives within `r` of a positive turn positive;
//! - erosion `E_r(A, B) = A \ N_r(A; B)`: positives within `r` of a negative turn negative;
//! - closing `C(A, B) = E_re(D_rd(A, B), E_rd(B, A))`: dilate, then erode by the negatives that
//!   survived (`E_rd(B, A)` = the new negative set);
//! - opening `O(A, B) = D_rd(E_re(A, B), D_re(B, A))`: erode, then dilate the survivors over the
//!   new negative set `D_re(B, A)`.
//!
//! The paper uses one `r`; the reference code takes two (closing: `dilate_d`, `erode_d`, e.g.
//! 0.95 / 0.9; opening: `erode_d`, `dilate_d`, e.g. 0.3 / 0.27), so both are parameters here.
//! With `erode_r ≤ dilate_r` (every use in the reference) the compositions above equal the
//! reference's `sparse_point_closing`/`sparse_point_opening` exactly: closing never removes an
//! original positive and opening never adds an original negative.
//!
//! Distances are tested exactly (`‖p − q‖² ≤ r²`) by existence queries on a hash grid
//! ([`crate::BallIndex`]), which answer "is any point within r" without collecting the
//! neighbourhood or finding the nearest; queries run in parallel with rayon and each writes only
//! its own mask entry, so results do not depend on the thread count. Points may live in any dimension `K` (3D, or 2D + time for SOGM points).

use crate::BallIndex;
use crate::MorphoError;

/// The positive set after an operator, as masks over the two inputs.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Selection {
    /// `positive[i]`: the i-th point of `A` is positive in the result.
    pub positive: Vec<bool>,
    /// `negative[j]`: the j-th point of `B` is positive in the result.
    pub negative: Vec<bool>,
}

/// "Is any point of the set within r of q", on a hash grid ([`BallIndex`]).
struct Proximity<const K: usize> {
    index: BallIndex<K>,
}

impl<const K: usize> Proximity<K> {
    /// The set `points`, for queries of radius `r`.
    fn new(points: &[[f32; K]], r: f32) -> Result<Self, MorphoError> {
        Ok(Proximity { index: BallIndex::new(points, r)? })
    }

    /// For every query with `active[i]` (all if `None`): is a point of the set within `r`?
    fn near(&self, queries: &[[f32; K]], active: Option<&[bool]>, r: f32) -> Vec<bool> {
        self.index.near(queries, active, r)
    }
}

fn check_radius(name: &'static str, value: f32) -> Result<(), MorphoError> {
    if value.is_finite() && value >= 0.0 { Ok(()) } else { Err(MorphoError::Radius { name, value }) }
}

fn check_points<const K: usize>(set: &'static str, points: &[[f32; K]]) -> Result<(), MorphoError> {
    match points.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
        Some(index) => Err(MorphoError::NonFinite { set, index }),
        None => Ok(()),
    }
}

/// Subset mask `N_r(X; Y)`: which points of `x` are within `r` of some point of `y`.
pub fn within<const K: usize>(x: &[[f32; K]], y: &[[f32; K]], r: f32) -> Result<Vec<bool>, MorphoError> {
    check_radius("r", r)?;
    check_points("positive", x)?;
    check_points("negative", y)?;
    Ok(Proximity::new(y, r)?.near(x, None, r))
}

/// Dilation `D_r(A, B) = A ∪ N_r(B; A)` (paper §III-C).
pub fn dilation<const K: usize>(
    positive: &[[f32; K]],
    negative: &[[f32; K]],
    r: f32,
) -> Result<Selection, MorphoError> {
    let gained = within(negative, positive, r)?;
    Ok(Selection { positive: vec![true; positive.len()], negative: gained })
}

/// Erosion `E_r(A, B) = A \ N_r(A; B)` (paper §III-C).
pub fn erosion<const K: usize>(positive: &[[f32; K]], negative: &[[f32; K]], r: f32) -> Result<Selection, MorphoError> {
    let lost = within(positive, negative, r)?;
    Ok(Selection { positive: lost.into_iter().map(|l| !l).collect(), negative: vec![false; negative.len()] })
}

/// Closing `E_erode_r(D_dilate_r(A, B), E_dilate_r(B, A))` (paper §III-C; reference
/// `sparse_point_closing(dilate_d, erode_d)`). Fills negative gaps narrower than about
/// `2·dilate_r` inside the positive set.
pub fn closing<const K: usize>(
    positive: &[[f32; K]],
    negative: &[[f32; K]],
    dilate_r: f32,
    erode_r: f32,
) -> Result<Selection, MorphoError> {
    check_radius("dilate_r", dilate_r)?;
    check_radius("erode_r", erode_r)?;
    check_points("positive", positive)?;
    check_points("negative", negative)?;
    // Negatives that stay negative after the dilation: E_rd(B, A).
    let near_a = Proximity::new(positive, dilate_r)?.near(negative, None, dilate_r);
    let remaining: Vec<[f32; K]> = negative.iter().zip(&near_a).filter(|(_, n)| !**n).map(|(p, _)| *p).collect();
    let rem = Proximity::new(&remaining, erode_r)?;
    // Erode D(A, B) = A ∪ N(B; A) by the remaining negatives.
    let a_lost = rem.near(positive, None, erode_r);
    let b_lost = rem.near(negative, Some(&near_a), erode_r);
    Ok(Selection {
        positive: a_lost.into_iter().map(|l| !l).collect(),
        negative: near_a.iter().zip(b_lost).map(|(&n, l)| n && !l).collect(),
    })
}

/// Opening `D_dilate_r(E_erode_r(A, B), D_erode_r(B, A))` (paper §III-C; reference
/// `sparse_point_opening(erode_d, dilate_d)`). Removes positive groups narrower than about
/// `2·erode_r`; the survivors win back positives within `dilate_r`.
pub fn opening<const K: usize>(
    positive: &[[f32; K]],
    negative: &[[f32; K]],
    erode_r: f32,
    dilate_r: f32,
) -> Result<Selection, MorphoError> {
    check_radius("erode_r", erode_r)?;
    check_radius("dilate_r", dilate_r)?;
    check_points("positive", positive)?;
    check_points("negative", negative)?;
    // Positives surviving the erosion: E_re(A, B).
    let near_b = Proximity::new(negative, erode_r)?.near(positive, None, erode_r);
    let survivors: Vec<[f32; K]> = positive.iter().zip(&near_b).filter(|(_, n)| !**n).map(|(p, _)| *p).collect();
    let surv = Proximity::new(&survivors, dilate_r)?;
    // Dilate the survivors over the new negatives D_re(B, A) = B ∪ N_re(A; B).
    let a_back = surv.near(positive, Some(&near_b), dilate_r);
    let b_gain = surv.near(negative, None, dilate_r);
    Ok(Selection { positive: near_b.iter().zip(a_back).map(|(&n, back)| !n || back).collect(), negative: b_gain })
}

/// Coordinates of the points of one set and their indices in the whole cloud.
type Part<const K: usize> = (Vec<[f32; K]>, Vec<usize>);

/// Splits `points` by masks into the positive and the negative part.
fn split<const K: usize>(
    points: &[[f32; K]],
    positive: &[bool],
    negative: &[bool],
) -> Result<(Part<K>, Part<K>), MorphoError> {
    for (mask, m) in [("positive", positive), ("negative", negative)] {
        if m.len() != points.len() {
            return Err(MorphoError::MaskLength { mask, got: m.len(), expected: points.len() });
        }
    }
    if let Some(index) = positive.iter().zip(negative).position(|(a, b)| *a && *b) {
        return Err(MorphoError::Overlap { index });
    }
    let (mut a, mut ai, mut b, mut bi) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (i, p) in points.iter().enumerate() {
        if positive[i] {
            a.push(*p);
            ai.push(i);
        } else if negative[i] {
            b.push(*p);
            bi.push(i);
        }
    }
    Ok(((a, ai), (b, bi)))
}

/// Scatters a [`Selection`] back to a mask over all points (points in neither set stay false).
fn merge(n: usize, sel: &Selection, ai: &[usize], bi: &[usize]) -> Vec<bool> {
    let mut out = vec![false; n];
    for (k, &i) in ai.iter().enumerate() {
        out[i] = sel.positive[k];
    }
    for (k, &i) in bi.iter().enumerate() {
        out[i] = sel.negative[k];
    }
    out
}

/// [`closing`] on one cloud with a positive and a negative mask (disjoint; points in neither
/// are ignored). Returns the new positive mask over all points, as the reference's
/// `sparse_point_closing(pts, positive_mask, negative_mask, dilate_d, erode_d)`.
pub fn closing_masked<const K: usize>(
    points: &[[f32; K]],
    positive: &[bool],
    negative: &[bool],
    dilate_r: f32,
    erode_r: f32,
) -> Result<Vec<bool>, MorphoError> {
    let ((a, ai), (b, bi)) = split(points, positive, negative)?;
    Ok(merge(points.len(), &closing(&a, &b, dilate_r, erode_r)?, &ai, &bi))
}

/// [`opening`] on one cloud with a positive and a negative mask; returns the new positive mask.
pub fn opening_masked<const K: usize>(
    points: &[[f32; K]],
    positive: &[bool],
    negative: &[bool],
    erode_r: f32,
    dilate_r: f32,
) -> Result<Vec<bool>, MorphoError> {
    let ((a, ai), (b, bi)) = split(points, positive, negative)?;
    Ok(merge(points.len(), &opening(&a, &b, erode_r, dilate_r)?, &ai, &bi))
}
