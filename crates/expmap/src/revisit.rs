//! Loop closures of one revisit, and the information they share.
//!
//! While the robot travels an old path again the attractor closes a loop at nearly every new view, each
//! from the experience its odometry counts from to the next experience of the old path. The closure's
//! error (where the robot really is relative to the matched experience, against the modelled
//! `closure_offset_along_m`) is then nearly the same for the whole traverse: the robot keeps to one side
//! of the old path (measured on the synthetic iRat bags, the across-track error has a lag-one correlation
//! of 0.983–0.998 between consecutive closures of one revisit, the heading 0.54–0.67, along 0.39–0.59). `N`
//! such closures weighted as independent tell the map `N` times what they know about their common error.
//!
//! Modelled as a first-order autoregression along the revisit (`e_k = ρ e_{k−1} + √(1−ρ²) ε_k` per axis,
//! σ the closure's, `ρ` the lag-one correlation), the generalised-least-squares information of the `N`
//! closures about their common offset is
//! ```text
//! 1ᵀ Σ⁻¹ 1 = (1 + (N − 1)·(1 − ρ)/(1 + ρ)) / σ²
//! ```
//! (Σ⁻¹ of an AR(1) sequence is tridiagonal: `(1, 1 + ρ², …, 1 + ρ², 1)` on the diagonal, `−ρ` beside
//! it, over `(1 − ρ²)σ²`): the effective sample size. So the first closure of a revisit keeps its
//! information and each closure that [`continues`] it carries `(1 − ρ)/(1 + ρ)` of it, per axis
//! ([`Params::closure_information_in_revisit`](crate::Params::closure_information_in_revisit)). What the
//! scaling gives up is the information about the *differences* of consecutive closures' errors, which
//! constrain the old path's shape between two matched experiences, an odometry link's business.
//!
//! Off by default (`closure_correlation_* = 0`, every closure independent): with the measured `ρ` the
//! synthetic bags' maps were no better and the ideal bag's worse (see the README, "Loop closures that
//! keep the robot where odometry puts it").
//!
//! The rule is on the links alone, so a reloaded map continues as the original would and `cogmap
//! evaluate` measures `ρ` on exactly the pairs the map scales.
//!
//! The exact model of a revisit's shared error is an unknown for it: with
//! [`Params::closure_revisit_offset`](crate::Params::closure_revisit_offset) every closure of revisit `r`
//! ([`revisits`]) is measured from the matched experience displaced by the revisit's offset `o_r`, a vertex
//! of the map's graph ([`Offset`]) with the prior `o_r ~ N(0, diag(σ_c²))`, each closure
//! keeping its own `σ_i² = σ² − σ_c²`: the closures' covariance within a revisit is `σ_i²·I + σ_c²·11ᵀ`.
//! Also off by default (ideal bag 0.018 → 0.015 m, the 16-minute bags within ±2 mm, one of them worse; see
//! the README).
use crate::graph::Offset;
use crate::map::Link;
use cogmap_core::Pose2;

/// Links back (in creation order) in which a new closure looks for the closure it continues: up to two
/// odometry links between two closures of one revisit (the traverse made a new experience or two where
/// the view did not match).
pub const MAX_LINK_GAP: usize = 3;

/// Largest difference of the matched experiences' ids between consecutive closures of one revisit:
/// the old path's experiences were made in order, so a traverse along it matches ids a few apart (on the
/// synthetic bags 1 or 2 for most pairs; a jump elsewhere differs by hundreds).
pub const MAX_ID_STEP: u32 = 5;

/// The index (in `before`, the links made so far) of the loop closure that a new closure to experience
/// `to` continues: the latest closure among the last [`MAX_LINK_GAP`] links, when its matched experience
/// is within [`MAX_ID_STEP`] ids of `to`.
pub fn previous(before: &[Link], to: u32) -> Option<usize> {
    let start = before.len().saturating_sub(MAX_LINK_GAP);
    let k = (start..before.len()).rev().find(|&k| before[k].loop_closure)?;
    (before[k].to.abs_diff(to) <= MAX_ID_STEP).then_some(k)
}

/// Whether a new loop closure to `to` continues the revisit of an earlier one ([`previous`]).
pub fn continues(before: &[Link], to: u32) -> bool {
    previous(before, to).is_some()
}

/// Every pair `(earlier, later)` of link indices where closure `later` continues closure `earlier`'s
/// revisit, in order: the pairs whose error correlation is `ρ`.
pub fn pairs(links: &[Link]) -> Vec<(usize, usize)> {
    links
        .iter()
        .enumerate()
        .filter(|(_, l)| l.loop_closure)
        .filter_map(|(k, l)| previous(&links[..k], l.to).map(|j| (j, k)))
        .collect()
}

/// The revisit of every link (`None` for odometry), numbered in order of their first closures: a closure
/// that continues an earlier one's revisit ([`previous`]) joins it, any other starts a new one. The
/// grouping of the map's offset vertices ([`Params::closure_revisit_offset`](crate::Params::closure_revisit_offset)).
pub fn revisits(links: &[Link]) -> Vec<Option<usize>> {
    let mut of: Vec<Option<usize>> = Vec::with_capacity(links.len());
    let mut count = 0;
    for (k, l) in links.iter().enumerate() {
        let r = l.loop_closure.then(|| {
            previous(&links[..k], l.to).and_then(|j| of[j]).unwrap_or_else(|| {
                count += 1;
                count - 1
            })
        });
        of.push(r);
    }
    of
}

/// The fraction of its information a closure that continues a revisit keeps on an axis whose errors
/// have lag-one correlation `rho`: `(1 − ρ)/(1 + ρ)` (1 at `ρ = 0`, 0 at `ρ = 1`), `ρ` clamped to `[0, 1]`.
pub fn information_fraction(rho: f64) -> f64 {
    let r = rho.clamp(0.0, 1.0);
    (1.0 - r) / (1.0 + r)
}

/// A vertex of the map's graph with [`Params::closure_revisit_offset`](crate::Params::closure_revisit_offset):
/// an experience (by id) or a revisit's offset (by revisit number).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Vertex {
    Experience(usize),
    Offset(usize),
}

/// The map's revisits and their offset vertices ([`Offset`]): a pure function of the links in their
/// order, so a reloaded map groups its closures as the original did. A closure that does not continue
/// a revisit ([`previous`]) starts one, and its offset vertex enters the graph then, after the
/// experiences its links name so far: vertices only append, so the solver's kept ordering, its low-rank
/// updates and its deferral of a cheap closure work as without offsets.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Revisits {
    /// The graph's vertices in order.
    pub(crate) vertices: Vec<Vertex>,
    /// The vertex of each experience.
    pub(crate) experience_vertex: Vec<usize>,
    /// Per revisit: its offset vertex, the link that started it, and the offset's current estimate.
    pub(crate) offsets: Vec<(usize, usize, Pose2)>,
    /// Per link grouped so far: the revisit of a loop closure, `None` for odometry.
    pub(crate) of_link: Vec<Option<usize>>,
}

impl Revisits {
    fn add_experiences(&mut self, up_to: usize) {
        while self.experience_vertex.len() < up_to {
            self.experience_vertex.push(self.vertices.len());
            self.vertices.push(Vertex::Experience(self.experience_vertex.len() - 1));
        }
    }

    /// Groups the links not grouped yet and gives vertices to `experiences` experiences.
    pub(crate) fn extend(&mut self, links: &[Link], experiences: usize) {
        for k in self.of_link.len()..links.len() {
            let l = &links[k];
            self.add_experiences(l.from.max(l.to) as usize + 1);
            let revisit = l.loop_closure.then(|| {
                previous(&links[..k], l.to).and_then(|j| self.of_link[j]).unwrap_or_else(|| {
                    self.offsets.push((self.vertices.len(), k, Pose2::default()));
                    self.vertices.push(Vertex::Offset(self.offsets.len() - 1));
                    self.offsets.len() - 1
                })
            });
            self.of_link.push(revisit);
        }
        self.add_experiences(experiences);
    }

    /// The offset of link `k` (grouped): its revisit's vertex, with `prior` when it started the revisit.
    pub(crate) fn offset(&self, k: usize, prior: [f64; 3]) -> Option<Offset> {
        self.of_link[k].map(|r| {
            let (vertex, first, _) = self.offsets[r];
            Offset { vertex, prior: if first == k { prior } else { [0.0; 3] } }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn link(from: u32, to: u32, loop_closure: bool) -> Link {
        Link {
            from,
            to,
            d: 0.01,
            heading_rad: 0.0,
            facing_rad: 0.0,
            delta_time_s: 0.1,
            loop_closure,
            information: [[0.0; 3]; 3],
            rejected: false,
        }
    }

    #[test]
    fn a_revisit_is_a_run_of_closures_to_neighbouring_experiences() {
        // a path 0 … 9, then experience 10 closes onto 3, 4, 5 (a new experience 11 between 4 and 5),
        // jumps to 8 from 11 (3 ids: same revisit), then, three odometry links later, closes onto 9
        let mut links: Vec<Link> = (0..10).map(|k| link(k, k + 1, false)).collect();
        links.extend([link(10, 3, true), link(10, 4, true), link(10, 11, false), link(11, 5, true)]);
        links.extend([link(11, 8, true), link(11, 12, false), link(12, 13, false), link(13, 14, false)]);
        links.push(link(14, 9, true));
        assert_eq!(previous(&links[..10], 3), None, "the first closure of a revisit");
        assert_eq!(previous(&links[..11], 4), Some(10));
        assert_eq!(previous(&links[..13], 5), Some(11), "one odometry link between");
        assert_eq!(previous(&links[..14], 8), Some(13));
        assert_eq!(previous(&links[..14], 40), None, "a jump elsewhere starts a new revisit");
        assert_eq!(previous(&links[..18], 9), None, "three odometry links between: a new revisit");
        assert_eq!(pairs(&links), vec![(10, 11), (11, 13), (13, 14)]);
        assert!(continues(&links[..11], 4) && !continues(&links[..10], 3));
        let mut want = vec![None; 10];
        want.extend([Some(0), Some(0), None, Some(0), Some(0), None, None, None, Some(1)]);
        assert_eq!(revisits(&links), want);
        let mut grouped = Revisits::default();
        grouped.extend(&links[..12], 13);
        grouped.extend(&links, 15);
        assert_eq!(grouped.of_link, want, "the map's offsets group as revisits() does");
        // the offset vertices enter after the experiences their first closure's links name: 0 … 10, then o₀
        assert_eq!(grouped.offsets.iter().map(|o| (o.0, o.1)).collect::<Vec<_>>(), vec![(11, 10), (16, 18)]);
        assert_eq!(grouped.vertices[11], Vertex::Offset(0));
        assert_eq!(grouped.experience_vertex[11], 12);
        assert_eq!(grouped.vertices.len(), 15 + 2);
    }

    #[test]
    fn scaled_information_is_the_ar1_information_about_the_common_offset() {
        // Σ⁻¹ of an AR(1) sequence of N unit-variance errors, summed: 1ᵀ Σ⁻¹ 1
        for (n, rho) in [(1usize, 0.5), (2, 0.5), (7, 0.8), (30, 0.98), (5, 0.0)] {
            let nf = n as f64;
            let diag = if n == 1 { 1.0 - rho * rho } else { 2.0 + (nf - 2.0) * (1.0 + rho * rho) };
            let exact = (diag - 2.0 * (nf - 1.0) * rho) / (1.0 - rho * rho);
            let scaled = 1.0 + (nf - 1.0) * information_fraction(rho);
            assert!((exact - scaled).abs() < 1e-9 * exact.max(1.0), "N = {n}, ρ = {rho}: {exact} vs {scaled}");
        }
        assert_eq!(information_fraction(0.0), 1.0);
        assert_eq!(information_fraction(1.5), 0.0);
        assert!((information_fraction(0.8) - 1.0 / 9.0).abs() < 1e-12);
    }
}
