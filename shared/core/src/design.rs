//! The within-subjects schedule: which order of the three algorithms each participant gets, the
//! simulated study's and the session's with people alike.
//!
//! The six orders are every permutation of the three algorithms. Over any six consecutive
//! participants every algorithm comes first, second and third twice, and follows every other
//! algorithm twice: for three conditions this is the Williams design (two 3 × 3 Latin squares),
//! so neither practice nor what came just before favours one of them. Participants are best a
//! multiple of six; with fewer, the last block is unbalanced and the report should say so.

use crate::policy::PolicyKind;

const H: PolicyKind = PolicyKind::Hindsight;
const P: PolicyKind = PolicyKind::PredictThenAct;
const C: PolicyKind = PolicyKind::Control;

/// The six orders; participant `i` (0-based) gets `ORDERS[i % 6]`.
pub const ORDERS: [[PolicyKind; 3]; 6] = [
    [H, P, C],
    [H, C, P],
    [P, H, C],
    [P, C, H],
    [C, H, P],
    [C, P, H],
];

/// The order of participant `n` (1-based, in the order they were registered).
pub fn order(n: usize) -> [PolicyKind; 3] {
    ORDERS[(n.max(1) - 1) % ORDERS.len()]
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn six_participants_balance_positions_and_carry_over() {
        for start in [1, 7, 13] {
            let orders: Vec<_> = (start..start + 6).map(order).collect();
            for k in PolicyKind::ALL {
                for pos in 0..3 {
                    assert_eq!(
                        orders.iter().filter(|o| o[pos] == k).count(),
                        2,
                        "{k} at {pos}"
                    );
                }
                for j in PolicyKind::ALL.into_iter().filter(|&j| j != k) {
                    let follows = orders
                        .iter()
                        .flat_map(|o| o.windows(2))
                        .filter(|w| w[0] == k && w[1] == j)
                        .count();
                    assert_eq!(follows, 2, "{j} after {k}");
                }
            }
        }
    }
}
