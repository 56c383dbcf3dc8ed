//! Constraint graph colouring: contact manifolds are split into colours so
//! that no two manifolds of one colour push the same body. The manifolds of
//! a colour can then be solved side by side in SIMD lanes, and solving them
//! one after another or all at once gives the same result.
//!
//! Greedy, in manifold order, so the colours are the same every time the
//! same contacts are found (determinism). Each body keeps a bit mask of the
//! colours it already has; a manifold takes the lowest colour free in both
//! its bodies' masks. Fixed and kinematic bodies are never written by the
//! solver, so they take no colour: a floor under a thousand boxes does not
//! force a thousand colours. A manifold that finds every colour taken goes to
//! the overflow, solved one at a time after the colours.

/// Colours available before the overflow (bits of a body's mask).
pub(crate) const COLOURS: usize = 64;
/// The colour of a manifold that found none free.
pub(crate) const OVERFLOW: u8 = COLOURS as u8;

/// Per-body colour masks, reused from step to step.
#[derive(Clone, Default)]
pub(crate) struct Colouring {
    masks: Vec<u64>,
}

impl Colouring {
    /// Colours each `(a, b)` pair (`None`: a body that takes no colour)
    /// into `out`, one entry per pair; `bodies` bounds the indices.
    pub(crate) fn colour(
        &mut self,
        bodies: usize,
        pairs: impl Iterator<Item = (Option<u32>, Option<u32>)>,
        out: &mut Vec<u8>,
    ) {
        self.masks.clear();
        self.masks.resize(bodies, 0);
        out.clear();
        for (a, b) in pairs {
            let used = a.map_or(0, |a| self.masks[a as usize]) | b.map_or(0, |b| self.masks[b as usize]);
            let free = !used;
            if free == 0 {
                out.push(OVERFLOW);
                continue;
            }
            let c = free.trailing_zeros();
            for body in [a, b].into_iter().flatten() {
                self.masks[body as usize] |= 1 << c;
            }
            out.push(c as u8);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// No colour holds two pairs that share a body, and a star of pairs
    /// around one body needs one colour per pair.
    #[test]
    fn colours_never_share_a_body() {
        let pairs: Vec<(Option<u32>, Option<u32>)> =
            (0..70u32).map(|i| (Some(0), Some(i + 1))).chain((1..40).map(|i| (Some(i), None))).collect();
        let mut c = Colouring::default();
        let mut out = Vec::new();
        c.colour(100, pairs.iter().copied(), &mut out);
        for (i, p) in pairs.iter().enumerate() {
            for (j, q) in pairs.iter().enumerate().skip(i + 1) {
                let shared = [p.0, p.1].iter().flatten().any(|x| [q.0, q.1].iter().flatten().any(|y| x == y));
                if shared && out[i] != OVERFLOW {
                    assert_ne!(out[i], out[j], "pairs {i} and {j} share a body and a colour");
                }
            }
        }
        // Body 0 is in 70 pairs: 64 colours, then the overflow.
        assert_eq!(out[..70].iter().filter(|&&c| c == OVERFLOW).count(), 6);
        // The same input gives the same colours.
        let mut again = Vec::new();
        c.colour(100, pairs.iter().copied(), &mut again);
        assert_eq!(out, again);
    }
}
